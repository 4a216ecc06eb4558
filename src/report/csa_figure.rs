//! Profiles along the airway (paper Fig. 18 style): a quantity against the
//! distance from AMS, one panel per side and passage; every subject a thin
//! grey line, the population's p10–p90 band shaded with its median dashed,
//! the average geometry bold. Used for the CSA, the hydraulic diameter and
//! the left–right asymmetry. Lines break where a subject lacks the part
//! (gaps longer than 1.5 slice spacings).

use super::plot::{FONT, Figure, palette};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

/// One panel.
#[derive(Debug, Clone, Default)]
pub struct ProfilePanel {
    /// Panel title, e.g. `right — inferior`.
    pub title: String,
    /// Each subject's (y mm, value) points in ascending y.
    pub subjects: Vec<Vec<(f64, f64)>>,
    /// (y, p10, p50, p90) per position, ascending y.
    pub band: Vec<(f64, f64, f64, f64)>,
    /// The average geometry's (y, value) points.
    pub average: Vec<(f64, f64)>,
}

/// The figure.
#[derive(Debug, Clone)]
pub struct ProfileFigure {
    /// Title.
    pub title: String,
    /// Value axis label, with units.
    pub y_label: String,
    /// Panels, row by row.
    pub panels: Vec<ProfilePanel>,
    /// Panels per row.
    pub columns: usize,
    /// Value axis symmetric about 0 with a zero line (asymmetry).
    pub zero_line: bool,
    /// One value range for all panels (passages, to compare them); else
    /// each panel has its own (totals: the nasopharynx is larger).
    pub shared_scale: bool,
}

/// Splits ascending points where the step exceeds 1.5 × the smallest step.
fn runs<T: Copy>(pts: &[T], y: impl Fn(&T) -> f64) -> Vec<Vec<T>> {
    let step = pts
        .windows(2)
        .map(|w| y(&w[1]) - y(&w[0]))
        .filter(|d| *d > 1e-9)
        .fold(f64::INFINITY, f64::min);
    let mut out: Vec<Vec<T>> = Vec::new();
    for (k, p) in pts.iter().enumerate() {
        if k == 0 || y(p) - y(&pts[k - 1]) > 1.5 * step {
            out.push(Vec::new());
        }
        out.last_mut().expect("a run").push(*p);
    }
    out
}

impl ProfileFigure {
    /// (x range, value range) of `panels`. Individual outliers (a hydraulic
    /// diameter where a side meets the nasopharynx has little wall) may
    /// leave the plot: the value range holds the band and the average
    /// (their 2nd to 98th percentile, so that one position where most
    /// subjects have little wall does not flatten the rest) with half their
    /// span of room, and the subjects within that.
    fn ranges(&self, panels: &[ProfilePanel]) -> ((f64, f64), (f64, f64)) {
        fn see(r: &mut (f64, f64), v: f64) {
            if v.is_finite() {
                *r = (r.0.min(v), r.1.max(v));
            }
        }
        let empty = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut x, mut subjects) = (empty, empty);
        let mut core_values: Vec<f64> = Vec::new();
        for p in panels {
            for &(a, b) in p.subjects.iter().flatten() {
                see(&mut x, a);
                see(&mut subjects, b);
            }
            for &(a, b) in &p.average {
                see(&mut x, a);
                core_values.push(b);
            }
            for &(a, lo, _, hi) in &p.band {
                see(&mut x, a);
                core_values.extend([lo, hi]);
            }
        }
        if !x.0.is_finite() {
            return ((0.0, 1.0), (0.0, 1.0));
        }
        let x = (x.0, x.1.max(x.0 + 1.0));
        core_values.retain(|v| v.is_finite());
        core_values.sort_by(f64::total_cmp);
        let core = if core_values.is_empty() {
            empty
        } else {
            let at = |q: f64| core_values[((core_values.len() - 1) as f64 * q).round() as usize];
            (at(0.02), at(0.98))
        };
        let mut v = if core.0.is_finite() {
            let room = 0.5 * (core.1 - core.0).max(1e-3);
            (
                subjects.0.max(core.0 - room).min(core.0),
                subjects.1.min(core.1 + room).max(core.1),
            )
        } else {
            subjects
        };
        if !v.0.is_finite() {
            v = (0.0, 1.0);
        }
        let v = if self.zero_line {
            let m = v.0.abs().max(v.1.abs()).max(1e-3) * 1.05;
            (-m, m)
        } else {
            (0.0, (v.1 * 1.05).max(1e-3))
        };
        (x, v)
    }
}

impl Figure for ProfileFigure {
    fn size(&self) -> (u32, u32) {
        let rows = self.panels.len().div_ceil(self.columns.max(1)) as u32;
        let cols = self.columns.max(1) as u32;
        ((520 * cols + 40).max(1000), 380 * rows + 70)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
        let (top, rest) = root.split_vertically(60);
        top.draw(&Text::new(
            self.title.clone(),
            (20, 18),
            (FONT, 22).into_font().style(FontStyle::Bold),
        ))
        .map_err(e)?;
        let cols = self.columns.max(1);
        let rows = self.panels.len().div_ceil(cols);
        let areas = rest.split_evenly((rows.max(1), cols));
        let ((x0, x1), shared) = self.ranges(&self.panels);
        let grey = RGBColor(150, 150, 150).mix(0.55);
        let band_fill = palette(5).mix(0.30);
        let average = palette(1);
        for (pi, (panel, area)) in self.panels.iter().zip(areas.iter()).enumerate() {
            let (v0, v1) = if self.shared_scale {
                shared
            } else {
                self.ranges(std::slice::from_ref(panel)).1
            };
            let decimals = if v1 - v0 < 5.0 { 2 } else { 0 };
            let mut chart = ChartBuilder::on(area)
                .caption(panel.title.clone(), (FONT, 18))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(65)
                .build_cartesian_2d(x0..x1, v0..v1)
                .map_err(e)?;
            chart
                .configure_mesh()
                .x_desc("distance from AMS, y (mm, normalised: AMS–choana = 60)")
                .y_desc(self.y_label.clone())
                .y_label_formatter(&|v| format!("{v:.decimals$}"))
                .x_label_formatter(&|v| format!("{v:.0}"))
                .label_style((FONT, 14))
                .axis_desc_style((FONT, 14))
                .light_line_style(TRANSPARENT)
                .draw()
                .map_err(e)?;
            for (k, run) in runs(&panel.band, |b| b.0).into_iter().enumerate() {
                let mut poly: Vec<(f64, f64)> = run.iter().map(|b| (b.0, b.1)).collect();
                poly.extend(run.iter().rev().map(|b| (b.0, b.3)));
                let s = chart
                    .draw_series(std::iter::once(Polygon::new(poly, band_fill.filled())))
                    .map_err(e)?;
                if pi == 0 && k == 0 {
                    s.label("p10–p90 of subjects").legend(move |(x, y)| {
                        Rectangle::new([(x, y - 6), (x + 24, y + 6)], band_fill.filled())
                    });
                }
            }
            for (k, run) in runs(&panel.band, |b| b.0).into_iter().enumerate() {
                let line: Vec<(f64, f64)> = run.iter().map(|b| (b.0, b.2)).collect();
                let style = palette(0).stroke_width(2);
                let s = chart
                    .draw_series(std::iter::once(DashedPathElement::new(line, 6, 4, style)))
                    .map_err(e)?;
                if pi == 0 && k == 0 {
                    s.label("median of subjects").legend(move |(x, y)| {
                        DashedPathElement::new(vec![(x, y), (x + 24, y)], 6, 4, style)
                    });
                }
            }
            let mut labelled = false;
            for subject in &panel.subjects {
                for run in runs(subject, |p| p.0) {
                    let s = chart
                        .draw_series(LineSeries::new(run, grey.stroke_width(1)))
                        .map_err(e)?;
                    if pi == 0 && !labelled {
                        labelled = true;
                        s.label("individual subjects").legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 24, y)], grey.stroke_width(1))
                        });
                    }
                }
            }
            if self.zero_line {
                chart
                    .draw_series(LineSeries::new(
                        vec![(x0, 0.0), (x1, 0.0)],
                        BLACK.stroke_width(1),
                    ))
                    .map_err(e)?;
            }
            for (k, run) in runs(&panel.average, |p| p.0).into_iter().enumerate() {
                let s = chart
                    .draw_series(LineSeries::new(run, average.stroke_width(3)))
                    .map_err(e)?;
                if pi == 0 && k == 0 {
                    s.label("average geometry").legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], average.stroke_width(3))
                    });
                }
            }
            if pi == 0 {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .label_font((FONT, 13))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .draw()
                    .map_err(e)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_break_at_gaps() {
        let pts = [(0.0, 1.0), (1.0, 1.0), (2.0, 1.0), (5.0, 1.0), (6.0, 1.0)];
        let r = runs(&pts, |p| p.0);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].len(), 3);
        assert_eq!(r[1], vec![(5.0, 1.0), (6.0, 1.0)]);
        assert!(runs(&[] as &[(f64, f64)], |p| p.0).is_empty());
    }
}
