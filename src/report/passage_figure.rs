//! One coronal cross-section with its passages in colour and the skeleton on
//! top, like the paper's Fig. 14 (*Per-passage CSA calculation*, `PAPER.md`).
//!
//! Colours (Okabe & Ito): inferior vermillion, middle bluish green, superior
//! blue, common grey; the right cavity in full colour, the left in a lighter
//! tint of the same hue, the nasopharynx (side `common`) dark grey. The
//! legend lists the passages present with their area in mm² of the slice
//! frame. The skeleton (after spur pruning) is black; each side's main branch
//! point is a white disc and the circle of the branch cut (r = 3 mm by
//! default) is dashed around it. Axes are the slice frame in mm: x patient
//! left positive (so patient right is on the left of the picture, as in a
//! radiological coronal view seen from the front), z superior positive, one
//! mm as long on both axes.

use super::plot::{FONT, Figure, palette};
use crate::skeleton::{Passage, Side, SliceLabels};
use crate::volume::Geometry2;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

/// The figure of one labelled slice.
pub struct PassageFigure<'a> {
    /// The labels (with per-side skeletons and branch points).
    pub labels: &'a SliceLabels,
    /// Pixel-to-plane map of the slice (mm).
    pub geometry: Geometry2,
    /// Title, e.g. `P001, y = 30 mm (normalised frame)`.
    pub title: String,
    /// Radius of the branch cut drawn around each main branch point (mm);
    /// `None` draws no circle.
    pub branch_cut_mm: Option<f64>,
}

/// Fill colour of a pixel of `side` labelled `passage`.
pub fn passage_colour(side: Side, passage: Passage) -> RGBColor {
    let base = match passage {
        Passage::Inferior => palette(1),
        Passage::Middle => palette(2),
        Passage::Superior => palette(0),
        Passage::Common => RGBColor(150, 150, 150),
    };
    match side {
        Side::Right => base,
        Side::Left => tint(base, 0.5),
        Side::Common => RGBColor(90, 90, 90),
    }
}

fn tint(c: RGBColor, f: f64) -> RGBColor {
    let m = |v: u8| (v as f64 + (255.0 - v as f64) * f).round() as u8;
    RGBColor(m(c.0), m(c.1), m(c.2))
}

fn legend_name(side: Side, passage: Passage) -> String {
    match side {
        Side::Common => "nasopharynx (common)".into(),
        Side::Right => format!("right {}", passage.name()),
        Side::Left => format!("left {}", passage.name()),
    }
}

const ORDER: [Passage; 4] = [
    Passage::Inferior,
    Passage::Middle,
    Passage::Superior,
    Passage::Common,
];

impl PassageFigure<'_> {
    fn position(&self, i: f64, j: f64) -> (f64, f64) {
        let v = self.geometry.origin + self.geometry.directions * nalgebra::Vector2::new(i, j);
        (v[0], v[1])
    }

    /// Pixel counts per (side, passage) in legend order.
    fn counts(&self) -> Vec<((Side, Passage), usize)> {
        let mut out = Vec::new();
        for side in [Side::Right, Side::Left, Side::Common] {
            for p in ORDER {
                let n = self
                    .labels
                    .side
                    .iter()
                    .zip(self.labels.passage.iter())
                    .filter(|(s, q)| **s == Some(side) && **q == Some(p))
                    .count();
                if n > 0 {
                    out.push(((side, p), n));
                }
            }
        }
        out
    }

    /// x and z ranges of the mask with a 3 mm margin.
    fn extent(&self) -> ((f64, f64), (f64, f64)) {
        let (mut x0, mut x1, mut z0, mut z1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for ((i, j), s) in self.labels.side.indexed_iter() {
            if s.is_some() {
                let (x, z) = self.position(i as f64, j as f64);
                x0 = x0.min(x);
                x1 = x1.max(x);
                z0 = z0.min(z);
                z1 = z1.max(z);
            }
        }
        if !x0.is_finite() {
            return ((-10.0, 10.0), (-10.0, 10.0));
        }
        let m = 3.0;
        ((x0 - m, x1 + m), (z0 - m, z1 + m))
    }
}

/// Grows the ranges so that one mm is as long on x as on z in a `w × h` plot.
fn equal_aspect(xs: (f64, f64), zs: (f64, f64), w: f64, h: f64) -> ((f64, f64), (f64, f64)) {
    let (dx, dz) = (xs.1 - xs.0, zs.1 - zs.0);
    if dx / w > dz / h {
        let g = (dx / w * h - dz) / 2.0;
        (xs, (zs.0 - g, zs.1 + g))
    } else {
        let g = (dz / h * w - dx) / 2.0;
        ((xs.0 - g, xs.1 + g), zs)
    }
}

const LEGEND_W: u32 = 290;
const X_LABEL: u32 = 60;
const Y_LABEL: u32 = 70;
const MARGIN: u32 = 15;
const CAPTION: u32 = 40;

impl Figure for PassageFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 800)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
        let (w, h) = self.size();
        let (plot, legend) = root.split_horizontally(w - LEGEND_W);
        let pw = (w - LEGEND_W - Y_LABEL - 2 * MARGIN) as f64;
        let ph = (h - X_LABEL - CAPTION - 2 * MARGIN) as f64;
        let (xs, zs) = self.extent();
        let (xs, zs) = equal_aspect(xs, zs, pw, ph);
        let mut chart = ChartBuilder::on(&plot)
            .caption(&self.title, (FONT, 24))
            .margin(MARGIN)
            .x_label_area_size(X_LABEL)
            .y_label_area_size(Y_LABEL)
            .build_cartesian_2d(xs.0..xs.1, zs.0..zs.1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .x_desc("x (mm, patient left +)")
            .y_desc("z (mm, superior +)")
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(225, 225, 225))
            .draw()
            .map_err(e)?;

        // Pixels as their footprint quadrilaterals.
        let quad = |i: usize, j: usize| -> Vec<(f64, f64)> {
            let (i, j) = (i as f64, j as f64);
            vec![
                self.position(i - 0.5, j - 0.5),
                self.position(i + 0.5, j - 0.5),
                self.position(i + 0.5, j + 0.5),
                self.position(i - 0.5, j + 0.5),
            ]
        };
        let labels = self.labels;
        chart
            .draw_series(
                labels
                    .side
                    .indexed_iter()
                    .zip(labels.passage.iter())
                    .filter_map(|(((i, j), s), p)| {
                        let (s, p) = ((*s)?, (*p)?);
                        Some(Polygon::new(quad(i, j), passage_colour(s, p).filled()))
                    }),
            )
            .map_err(e)?;
        for side in &labels.sides {
            chart
                .draw_series(
                    side.skeleton
                        .indexed_iter()
                        .filter(|(_, v)| **v)
                        .map(|((i, j), _)| Polygon::new(quad(i, j), BLACK.filled())),
                )
                .map_err(e)?;
        }
        for side in &labels.sides {
            let Some(bp) = side.main_branch_point else {
                continue;
            };
            let c = self.position(bp[0] as f64, bp[1] as f64);
            if let Some(r) = self.branch_cut_mm {
                let circle: Vec<(f64, f64)> = (0..=72)
                    .map(|k| {
                        let t = k as f64 / 72.0 * std::f64::consts::TAU;
                        (c.0 + r * t.cos(), c.1 + r * t.sin())
                    })
                    .collect();
                chart
                    .draw_series(std::iter::once(DashedPathElement::new(
                        circle,
                        4,
                        3,
                        BLACK.stroke_width(1),
                    )))
                    .map_err(e)?;
            }
            chart
                .draw_series(std::iter::once(Circle::new(c, 6, WHITE.filled())))
                .map_err(e)?;
            chart
                .draw_series(std::iter::once(Circle::new(c, 6, BLACK.stroke_width(2))))
                .map_err(e)?;
        }

        // Legend.
        let area = self.geometry.directions.determinant().abs();
        let font = (FONT, 17).into_font();
        let mut y = MARGIN as i32 + CAPTION as i32 + 10;
        legend
            .draw(&Text::new(
                "passage (area)",
                (10, y),
                (FONT, 18).into_font().style(FontStyle::Bold),
            ))
            .map_err(e)?;
        y += 32;
        for ((s, p), n) in self.counts() {
            legend
                .draw(&Rectangle::new(
                    [(10, y), (32, y + 18)],
                    passage_colour(s, p).filled(),
                ))
                .map_err(e)?;
            legend
                .draw(&Rectangle::new(
                    [(10, y), (32, y + 18)],
                    BLACK.stroke_width(1),
                ))
                .map_err(e)?;
            legend
                .draw(&Text::new(
                    format!("{} ({:.0} mm²)", legend_name(s, p), n as f64 * area),
                    (40, y),
                    font.clone(),
                ))
                .map_err(e)?;
            y += 28;
        }
        y += 10;
        legend
            .draw(&Rectangle::new([(14, y + 5), (28, y + 13)], BLACK.filled()))
            .map_err(e)?;
        legend
            .draw(&Text::new("skeleton (pruned)", (40, y), font.clone()))
            .map_err(e)?;
        y += 28;
        legend
            .draw(&Circle::new((21, y + 9), 6, BLACK.stroke_width(2)))
            .map_err(e)?;
        legend
            .draw(&Text::new("main branch point", (40, y), font.clone()))
            .map_err(e)?;
        if let Some(r) = self.branch_cut_mm {
            y += 28;
            legend
                .draw(&DashedPathElement::new(
                    vec![(10, y + 9), (32, y + 9)],
                    4,
                    3,
                    BLACK.stroke_width(1),
                ))
                .map_err(e)?;
            legend
                .draw(&Text::new(
                    format!("branch cut, r = {r} mm"),
                    (40, y),
                    font.clone(),
                ))
                .map_err(e)?;
        }
        for (k, w) in labels.warnings.iter().enumerate() {
            let crate::skeleton::LabelWarning::NoBranchPoint { side } = w;
            let name = match side {
                Side::Right => "right",
                Side::Left => "left",
                Side::Common => "common",
            };
            legend
                .draw(&Text::new(
                    format!("no branch point on the {name} side"),
                    (10, y + 50 + 26 * k as i32),
                    (FONT, 15).into_font(),
                ))
                .map_err(e)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_differ_by_passage_and_side() {
        let mut seen = std::collections::BTreeSet::new();
        for s in [Side::Right, Side::Left] {
            for p in ORDER {
                let c = passage_colour(s, p);
                assert!(seen.insert((c.0, c.1, c.2)), "{s:?} {p:?}");
            }
        }
        assert!(seen.insert({
            let c = passage_colour(Side::Common, Passage::Common);
            (c.0, c.1, c.2)
        }));
    }

    #[test]
    fn equal_aspect_gives_equal_mm_per_pixel() {
        let ((x0, x1), (z0, z1)) = equal_aspect((-20.0, 0.0), (-10.0, 30.0), 600.0, 400.0);
        assert!(((x1 - x0) / 600.0 - (z1 - z0) / 400.0).abs() < 1e-12);
        assert_eq!((z0, z1), (-10.0, 30.0));
    }
}
