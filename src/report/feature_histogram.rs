//! Histogram of the number of features matched per subject (paper Fig. 17).

use super::plot::{FONT, Figure, palette};
use plotters::coord::Shift;
use plotters::prelude::*;

/// The figure: one count per subject, 0..=max.
pub struct FeatureHistogram {
    /// Title.
    pub title: String,
    /// Features matched, one value per subject.
    pub counts: Vec<usize>,
    /// Largest possible count (8).
    pub max: usize,
}

impl Figure for FeatureHistogram {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
        let mut bins = vec![0usize; self.max + 1];
        for &c in &self.counts {
            bins[c.min(self.max)] += 1;
        }
        let top = (*bins.iter().max().unwrap_or(&1)).max(1) as f64 * 1.15;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 22))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5f64..(self.max as f64 + 0.5), 0f64..top)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(format!("features matched (of {})", self.max))
            .y_desc("subjects")
            .x_labels(self.max + 1)
            .x_label_formatter(&|v| format!("{}", v.round() as i64))
            .y_label_formatter(&|v| format!("{}", v.round() as i64))
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(WHITE)
            .draw()
            .map_err(e)?;
        chart
            .draw_series(bins.iter().enumerate().map(|(i, &n)| {
                Rectangle::new(
                    [(i as f64 - 0.4, 0.0), (i as f64 + 0.4, n as f64)],
                    palette(0).filled(),
                )
            }))
            .map_err(e)?;
        Ok(())
    }
}
