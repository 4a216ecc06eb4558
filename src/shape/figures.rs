//! Figures of the shape analysis (plotters, through [`crate::report::plot`]):
//! PC1–PC2 scatter by group with 95 % ellipses, scree plot, mean shape with
//! vectors to the ±2 SD shapes of a PC, and a thin-plate-spline deformation
//! grid between two shapes (geomorph `plotRefToTarget(method = "TPS")`).
//! 3-D shapes are drawn in their first two (principal) axes.

use super::Config;
use super::tps::Tps;
use crate::report::plot::{FONT, Figure, palette};
use nalgebra::DMatrix;
use plotters::coord::Shift;
use plotters::prelude::*;

/// 95 % quantile of χ² with 2 degrees of freedom (`-2 ln 0.05`).
const CHI2_2_95: f64 = 5.991_464_547_107_979;

fn e<E: std::fmt::Display>(x: E) -> String {
    x.to_string()
}

/// Expands ranges so that one unit is as long on x as on y for a plot area of
/// `w × h` pixels, with a 8 % margin.
fn equal_aspect(xs: (f64, f64), ys: (f64, f64), w: f64, h: f64) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1) = xs;
    let (mut y0, mut y1) = ys;
    let pad = 0.08 * (x1 - x0).max(y1 - y0).max(1e-12);
    x0 -= pad;
    x1 += pad;
    y0 -= pad;
    y1 += pad;
    let (dx, dy) = (x1 - x0, y1 - y0);
    if dx / w > dy / h {
        let grow = dx / w * h - dy;
        y0 -= grow / 2.0;
        y1 += grow / 2.0;
    } else {
        let grow = dy / h * w - dx;
        x0 -= grow / 2.0;
        x1 += grow / 2.0;
    }
    ((x0, x1), (y0, y1))
}

fn bounds<'a>(pts: impl Iterator<Item = &'a (f64, f64)>) -> ((f64, f64), (f64, f64)) {
    let mut b = (
        (f64::INFINITY, f64::NEG_INFINITY),
        (f64::INFINITY, f64::NEG_INFINITY),
    );
    for &(x, y) in pts {
        b.0.0 = b.0.0.min(x);
        b.0.1 = b.0.1.max(x);
        b.1.0 = b.1.0.min(y);
        b.1.1 = b.1.1.max(y);
    }
    if !b.0.0.is_finite() {
        return ((-1.0, 1.0), (-1.0, 1.0));
    }
    b
}

/// The 95 % data ellipse of points (mean ± √χ²₂(0.95) along the covariance axes).
pub fn ellipse(pts: &[(f64, f64)], segments: usize) -> Option<Vec<(f64, f64)>> {
    let n = pts.len();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / nf;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / nf;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for &(x, y) in pts {
        sxx += (x - mx) * (x - mx);
        syy += (y - my) * (y - my);
        sxy += (x - mx) * (y - my);
    }
    let c = nalgebra::Matrix2::new(sxx, sxy, sxy, syy) / (nf - 1.0);
    let eig = nalgebra::SymmetricEigen::new(c);
    let r = CHI2_2_95.sqrt();
    let (a, b) = (
        eig.eigenvalues[0].max(0.0).sqrt() * r,
        eig.eigenvalues[1].max(0.0).sqrt() * r,
    );
    let (u, v) = (eig.eigenvectors.column(0), eig.eigenvectors.column(1));
    Some(
        (0..=segments)
            .map(|i| {
                let t = i as f64 / segments as f64 * std::f64::consts::TAU;
                let (ct, st) = (t.cos() * a, t.sin() * b);
                (mx + ct * u[0] + st * v[0], my + ct * u[1] + st * v[1])
            })
            .collect(),
    )
}

/// PC scatter by group, with 95 % ellipses and % variance on the axes.
#[derive(Debug, Clone)]
pub struct PcScatter {
    /// (PC a, PC b) scores per specimen.
    pub points: Vec<(f64, f64)>,
    /// Group label per specimen (empty: one group).
    pub groups: Vec<String>,
    /// 1-based PC numbers on the axes.
    pub pcs: (usize, usize),
    /// Their proportions of variance (fractions).
    pub proportions: (f64, f64),
    /// Title.
    pub title: String,
}

impl Figure for PcScatter {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let (xr, yr) = bounds(self.points.iter());
        let mut levels: Vec<String> = self.groups.clone();
        levels.sort();
        levels.dedup();
        let mut all = self.points.clone();
        let mut ells = Vec::new();
        for (gi, l) in levels.iter().enumerate() {
            let pts: Vec<(f64, f64)> = self
                .points
                .iter()
                .zip(&self.groups)
                .filter(|(_, g)| *g == l)
                .map(|(p, _)| *p)
                .collect();
            if let Some(el) = ellipse(&pts, 120) {
                all.extend(el.iter().copied());
                ells.push((gi, el));
            }
        }
        if self.groups.is_empty()
            && let Some(el) = ellipse(&self.points, 120)
        {
            all.extend(el.iter().copied());
            ells.push((0, el));
        }
        let (xr2, yr2) = bounds(all.iter());
        let xr = (xr.0.min(xr2.0), xr.1.max(xr2.1));
        let yr = (yr.0.min(yr2.0), yr.1.max(yr2.1));
        let (xr, yr) = equal_aspect(xr, yr, 760.0, 470.0);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 22))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(format!(
                "PC{} score ({:.1} % of shape variance)",
                self.pcs.0,
                100.0 * self.proportions.0
            ))
            .y_desc(format!(
                "PC{} score ({:.1} % of shape variance)",
                self.pcs.1,
                100.0 * self.proportions.1
            ))
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(WHITE)
            .draw()
            .map_err(e)?;
        let grouped = !self.groups.is_empty();
        let series_levels: Vec<String> = if grouped {
            levels.clone()
        } else {
            vec!["specimens".into()]
        };
        for (gi, l) in series_levels.iter().enumerate() {
            let col = palette(gi);
            let pts: Vec<(f64, f64)> = if grouped {
                self.points
                    .iter()
                    .zip(&self.groups)
                    .filter(|(_, g)| *g == l)
                    .map(|(p, _)| *p)
                    .collect()
            } else {
                self.points.clone()
            };
            let count = pts.len();
            chart
                .draw_series(pts.into_iter().map(|p| Circle::new(p, 5, col.filled())))
                .map_err(e)?
                .label(format!("{l} (n = {count})"))
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, col.filled()));
        }
        for (gi, el) in ells {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    el,
                    palette(gi).stroke_width(2),
                )))
                .map_err(e)?;
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, 0.0), (0.0, 0.0)],
                BLACK,
            )))
            .map_err(e)?
            .label("95 % ellipses")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        chart
            .configure_series_labels()
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
        Ok(())
    }
}

/// Scree plot: % of variance per PC (bars) and cumulative % (line).
#[derive(Debug, Clone)]
pub struct Scree {
    /// Proportions of variance (fractions), PC1 first.
    pub proportions: Vec<f64>,
    /// Title.
    pub title: String,
}

impl Figure for Scree {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let m = self.proportions.len().min(20);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 22))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.5f64..(m as f64 + 0.5), 0f64..100.0)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("principal component")
            .y_desc("shape variance (%)")
            .x_labels(m.min(20))
            .x_label_formatter(&|v| format!("{}", v.round() as i64))
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(WHITE)
            .draw()
            .map_err(e)?;
        let col = palette(0);
        chart
            .draw_series((0..m).map(|i| {
                let x = i as f64 + 1.0;
                Rectangle::new(
                    [(x - 0.35, 0.0), (x + 0.35, 100.0 * self.proportions[i])],
                    col.filled(),
                )
            }))
            .map_err(e)?
            .label("per component")
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], col.filled()));
        let mut cum = 0.0;
        let line: Vec<(f64, f64)> = (0..m)
            .map(|i| {
                cum += 100.0 * self.proportions[i];
                (i as f64 + 1.0, cum)
            })
            .collect();
        let c2 = palette(1);
        chart
            .draw_series(LineSeries::new(line.clone(), c2.stroke_width(2)))
            .map_err(e)?
            .label("cumulative")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c2.stroke_width(2)));
        chart
            .draw_series(line.into_iter().map(|p| Circle::new(p, 4, c2.filled())))
            .map_err(e)?;
        chart
            .configure_series_labels()
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::MiddleRight)
            .draw()
            .map_err(e)?;
        Ok(())
    }
}

fn xy(c: &Config) -> Vec<(f64, f64)> {
    (0..c.nrows()).map(|i| (c[(i, 0)], c[(i, 1)])).collect()
}

/// The mean shape with vectors to the shapes at −2 SD and +2 SD along a PC.
#[derive(Debug, Clone)]
pub struct MeanShapeVectors {
    /// Mean shape.
    pub mean: Config,
    /// Shape at −2 SD.
    pub minus: Config,
    /// Shape at +2 SD.
    pub plus: Config,
    /// 1-based PC.
    pub pc: usize,
    /// Its proportion of variance.
    pub proportion: f64,
}

impl Figure for MeanShapeVectors {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let (m, lo, hi) = (xy(&self.mean), xy(&self.minus), xy(&self.plus));
        let all: Vec<(f64, f64)> = m.iter().chain(&lo).chain(&hi).copied().collect();
        let (xr, yr) = bounds(all.iter());
        let (xr, yr) = equal_aspect(xr, yr, 760.0, 470.0);
        let axes = if self.mean.ncols() == 3 {
            " (first two principal axes of 3-D shapes)"
        } else {
            ""
        };
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Mean shape and PC{} at ±2 SD ({:.1} % of variance){axes}",
                    self.pc,
                    100.0 * self.proportion
                ),
                (FONT, 20),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("x (Procrustes units)")
            .y_desc("y (Procrustes units)")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(WHITE)
            .draw()
            .map_err(e)?;
        for (shape, col, label) in [(&lo, palette(0), "−2 SD"), (&hi, palette(1), "+2 SD")] {
            chart
                .draw_series(
                    m.iter()
                        .zip(shape.iter())
                        .map(|(a, b)| PathElement::new(vec![*a, *b], col.stroke_width(2))),
                )
                .map_err(e)?
                .label(format!("vector to PC{} {label}", self.pc))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                });
            chart
                .draw_series(shape.iter().map(|p| Circle::new(*p, 3, col.filled())))
                .map_err(e)?;
        }
        chart
            .draw_series(m.iter().map(|p| Circle::new(*p, 5, BLACK.filled())))
            .map_err(e)?
            .label("mean shape")
            .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.filled()));
        chart
            .configure_series_labels()
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
        Ok(())
    }
}

/// A thin-plate-spline deformation grid from a reference to a target shape.
#[derive(Debug, Clone)]
pub struct TpsGrid {
    /// Reference shape.
    pub reference: Config,
    /// Target shape.
    pub target: Config,
    /// Reference label.
    pub reference_label: String,
    /// Target label.
    pub target_label: String,
    /// Exaggeration of the difference (1 = none).
    pub magnification: f64,
    /// Grid lines per axis.
    pub lines: usize,
}

impl TpsGrid {
    /// The warped grid as polylines (`lines` horizontal, then vertical),
    /// in the x–y plane of the reference (z = mean z for 3-D shapes).
    pub fn warped_lines(&self) -> Result<Vec<Vec<(f64, f64)>>, String> {
        let k = self.reference.ncols();
        let tgt = &self.reference + (&self.target - &self.reference) * self.magnification;
        let tps = Tps::fit(&self.reference, &tgt).map_err(e)?;
        let ((x0, x1), (y0, y1)) = bounds(xy(&self.reference).iter());
        let (px, py) = (0.1 * (x1 - x0), 0.1 * (y1 - y0));
        let (x0, x1, y0, y1) = (x0 - px, x1 + px, y0 - py, y1 + py);
        let z = if k == 3 {
            self.reference.column(2).mean()
        } else {
            0.0
        };
        let n = self.lines.max(2);
        let fine = 60;
        let mut out = Vec::new();
        for dir in 0..2 {
            for i in 0..n {
                let t = i as f64 / (n - 1) as f64;
                let pts = DMatrix::from_fn(fine + 1, k, |j, d| {
                    let s = j as f64 / fine as f64;
                    let (x, y) = if dir == 0 {
                        (x0 + s * (x1 - x0), y0 + t * (y1 - y0))
                    } else {
                        (x0 + t * (x1 - x0), y0 + s * (y1 - y0))
                    };
                    [x, y, z][d]
                });
                let w = tps.apply(&pts);
                out.push((0..w.nrows()).map(|j| (w[(j, 0)], w[(j, 1)])).collect());
            }
        }
        Ok(out)
    }
}

impl TpsGrid {
    /// The grid with its spline fitted and its lines warped once, to be
    /// drawn any number of times (an SVG and a PNG: the fit of a 3-D shape
    /// of a few thousand points is a dense solve of that size).
    pub fn warped(&self) -> Result<WarpedTpsGrid<'_>, String> {
        Ok(WarpedTpsGrid {
            grid: self,
            lines: self.warped_lines()?,
        })
    }
}

/// A [`TpsGrid`] with its warped lines ([`TpsGrid::warped`]).
pub struct WarpedTpsGrid<'a> {
    grid: &'a TpsGrid,
    lines: Vec<Vec<(f64, f64)>>,
}

impl Figure for TpsGrid {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        self.warped()?.draw(root)
    }
}

impl Figure for WarpedTpsGrid<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let grid = self.lines.clone();
        let g = self.grid;
        let tgt = &g.reference + (&g.target - &g.reference) * g.magnification;
        let (r, t) = (xy(&g.reference), xy(&tgt));
        let all: Vec<(f64, f64)> = grid.iter().flatten().chain(&r).chain(&t).copied().collect();
        let (xr, yr) = bounds(all.iter());
        let (xr, yr) = equal_aspect(xr, yr, 760.0, 470.0);
        let mut mag = if (g.magnification - 1.0).abs() > 1e-12 {
            format!(", difference ×{}", g.magnification)
        } else {
            String::new()
        };
        if g.reference.ncols() == 3 {
            mag.push_str(" (x–y plane of 3-D shapes)");
        }
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("TPS grid: {} → {}{mag}", g.reference_label, g.target_label),
                (FONT, 20),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("x (Procrustes units)")
            .y_desc("y (Procrustes units)")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(WHITE)
            .draw()
            .map_err(e)?;
        let gc = RGBColor(120, 120, 120);
        chart
            .draw_series(
                grid.into_iter()
                    .map(|l| PathElement::new(l, gc.stroke_width(1))),
            )
            .map_err(e)?
            .label("deformed grid")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], gc.stroke_width(1)));
        let rc = palette(0);
        chart
            .draw_series(r.iter().map(|p| Circle::new(*p, 4, rc.filled())))
            .map_err(e)?
            .label(g.reference_label.clone())
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, rc.filled()));
        let tc = palette(1);
        chart
            .draw_series(t.iter().map(|p| Circle::new(*p, 4, tc.filled())))
            .map_err(e)?
            .label(g.target_label.clone())
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, tc.filled()));
        chart
            .configure_series_labels()
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ellipse_of_isotropic_points_is_a_circle_of_the_chi2_radius() {
        let pts = vec![(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)];
        let el = ellipse(&pts, 8).unwrap();
        // variance 2/3 per axis
        let r = (CHI2_2_95 * 2.0 / 3.0).sqrt();
        for (x, y) in el {
            assert!(((x * x + y * y).sqrt() - r).abs() < 1e-12);
        }
        assert!(ellipse(&pts[..2], 8).is_none());
    }

    #[test]
    fn identity_grid_is_straight() {
        let r = Config::from_row_slice(4, 2, &[0., 0., 1., 0., 1., 1., 0.2, 0.8]);
        let g = TpsGrid {
            reference: r.clone(),
            target: r,
            reference_label: "a".into(),
            target_label: "b".into(),
            magnification: 3.0,
            lines: 5,
        };
        let lines = g.warped_lines().unwrap();
        assert_eq!(lines.len(), 10);
        let y0 = lines[0][0].1;
        assert!(lines[0].iter().all(|p| (p.1 - y0).abs() < 1e-9));
    }
}
