//! Overlap vs stiffness (paper Fig. 16): per slice position, the pooled
//! pairwise Dice (top) and the Jaccard of all subjects (bottom) of the warped
//! slice images, one curve per λ and for the `rigid` and `none` baselines.

use super::plot::{Figure, draw_legend, draw_mesh, palette, title_band};
use plotters::coord::Shift;
use plotters::prelude::*;

/// One curve: its label (`λ = 1`, `rigid`, `none`) and (y_mm, jaccard, dice) points.
#[derive(Debug, Clone)]
pub struct OverlapCurve {
    /// Legend label.
    pub label: String,
    /// (y mm, jaccard, dice).
    pub points: Vec<(f64, f64, f64)>,
}

/// Picks the plotted value of a (y, jaccard, dice) point.
type Pick = fn(&(f64, f64, f64)) -> f64;

/// The figure.
pub struct OverlapFigure {
    /// Title.
    pub title: String,
    /// Curves, drawn in order.
    pub curves: Vec<OverlapCurve>,
}

impl Figure for OverlapFigure {
    fn size(&self) -> (u32, u32) {
        (1000, 900)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
        let rest = title_band(root, &self.title)?;
        let panels = rest.split_evenly((2, 1));
        let (y0, y1) = self
            .curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.0))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
                (a.min(y), b.max(y))
            });
        let (y0, y1) = if y0.is_finite() {
            (y0, y1.max(y0 + 1.0))
        } else {
            (0.0, 1.0)
        };
        for (pi, panel) in panels.iter().enumerate() {
            let (name, pick): (&str, Pick) = if pi == 0 {
                ("pooled pairwise Dice", |p| p.2)
            } else {
                ("Jaccard (covered by all / by any)", |p| p.1)
            };
            let mut chart = ChartBuilder::on(panel)
                .margin(15)
                .x_label_area_size(50)
                .y_label_area_size(70)
                .build_cartesian_2d(y0..y1, 0f64..1.0)
                .map_err(e)?;
            draw_mesh(
                &mut chart,
                "distance from AMS, y (mm, normalised frame: AMS–choana = 60 mm)",
                name,
            )?;
            for (ci, c) in self.curves.iter().enumerate() {
                let colour = match c.label.as_str() {
                    "none" => RGBColor(120, 120, 120),
                    "rigid" => palette(7),
                    _ => palette(ci),
                };
                let style = ShapeStyle {
                    color: colour.to_rgba(),
                    filled: false,
                    stroke_width: if c.label == "none" || c.label == "rigid" {
                        3
                    } else {
                        2
                    },
                };
                let pts: Vec<(f64, f64)> = c.points.iter().map(|p| (p.0, pick(p))).collect();
                let s = chart.draw_series(LineSeries::new(pts, style)).map_err(e)?;
                if pi == 0 {
                    s.label(c.label.clone())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
                }
            }
            if pi == 0 {
                draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
            }
        }
        Ok(())
    }
}
