//! Gallery of the average geometry beside the frequency atlas (paper Fig. 15
//! shows the atlas; Fig. 20 the average's sections): every k-th cross-section
//! of the median mask, coloured by class, next to the per-pixel fraction of
//! warped subjects covering that pixel at the same position along the airway,
//! with a colour bar and a 10 mm scale bar.
//!
//! Array contract: `average.classes` and `frequency` are both `[[ix, j, iz]]`
//! on the same grid (x across, j the slice index, z up), frequency in 0–1.

use super::plot::{FONT, Figure};
use super::stack_sheet::{class_colour, draw_class_legend};
use crate::slice::SliceStack;
use ndarray::Array3;
use plotters::prelude::*;

/// The gallery figure.
pub struct AtlasGallery<'a> {
    /// The average (median mask) stack.
    pub average: &'a SliceStack,
    /// Frequency atlas on the same grid, 0–1.
    pub frequency: &'a Array3<f32>,
    /// Slice step.
    pub step: usize,
    /// Figure title.
    pub title: String,
    /// Pairs (average + atlas) per row.
    pub pairs_per_row: usize,
    /// How the average was taken from the atlas (printed under the panels),
    /// e.g. `median mask: atlas ≥ 0.5`.
    pub rule: String,
}

/// Sequential colour of a frequency in 0–1: white → dark blue (ColorBrewer
/// "Blues", interpolated linearly between its 3 end and mid stops).
pub fn frequency_colour(f: f32) -> RGBColor {
    let stops = [
        (0.0f32, [247.0f32, 251.0, 255.0]),
        (0.5, [107.0, 174.0, 214.0]),
        (1.0, [8.0, 48.0, 107.0]),
    ];
    let f = f.clamp(0.0, 1.0);
    let (a, b) = if f <= 0.5 {
        (stops[0], stops[1])
    } else {
        (stops[1], stops[2])
    };
    let t = (f - a.0) / (b.0 - a.0);
    let c = |k: usize| (a.1[k] + t * (b.1[k] - a.1[k])).round() as u8;
    RGBColor(c(0), c(1), c(2))
}

impl AtlasGallery<'_> {
    fn indices(&self) -> Vec<usize> {
        let n = self.average.len().min(self.frequency.shape()[1]);
        (0..n).step_by(self.step.max(1)).collect()
    }
    fn panel_px(&self) -> (u32, u32) {
        let (nx, _, nz) = self.average.classes.dim();
        let scale = (130.0 / nx as f64).min(1.5);
        ((nx as f64 * scale) as u32, (nz as f64 * scale) as u32)
    }
    fn cell_w(&self) -> i32 {
        let (w, _) = self.panel_px();
        2 * w as i32 + 4 + 22
    }
}

impl Figure for AtlasGallery<'_> {
    fn size(&self) -> (u32, u32) {
        let n = self.indices().len().max(1);
        let cols = self.pairs_per_row.max(1);
        let rows = n.div_ceil(cols);
        let (_, h) = self.panel_px();
        (
            (cols as i32 * self.cell_w() + 20) as u32,
            rows as u32 * (h + 30) + 150,
        )
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
        super::plot::gallery_title(root, &self.title)?;
        // Legend: classes of the average, then the colour bar of the atlas.
        draw_class_legend(
            root,
            &[(1, "right cavity"), (2, "left cavity"), (3, "nasopharynx")],
            150,
        )?;
        let bx = 10 + 3 * 150 + 20;
        let bw = 200;
        for k in 0..bw {
            root.draw(&Rectangle::new(
                [(bx + k, 40), (bx + k + 1, 54)],
                frequency_colour(k as f32 / (bw - 1) as f32).filled(),
            ))
            .map_err(e)?;
        }
        root.draw(&Rectangle::new([(bx, 40), (bx + bw, 54)], BLACK))
            .map_err(e)?;
        for (t, label) in [(0.0, "0"), (0.5, "0.5"), (1.0, "1")] {
            let x = bx + (t * bw as f64) as i32;
            root.draw(&PathElement::new(vec![(x, 54), (x, 58)], BLACK))
                .map_err(e)?;
            root.draw(&Text::new(
                label.to_string(),
                (x - 6, 60),
                (FONT, 12).into_font(),
            ))
            .map_err(e)?;
        }
        root.draw(&Text::new(
            "atlas: fraction of subjects covering the pixel".to_string(),
            (bx + bw + 10, 40),
            (FONT, 14).into_font(),
        ))
        .map_err(e)?;

        let (w, h) = self.panel_px();
        let (nx, _, nz) = self.average.classes.dim();
        let sx = nx as f64 / w as f64;
        let sz = nz as f64 / h as f64;
        let cols = self.pairs_per_row.max(1);
        for (p, &i) in self.indices().iter().enumerate() {
            let col = (p % cols) as i32;
            let row = (p / cols) as i32;
            let x0 = 10 + col * self.cell_w();
            let y0 = 86 + row * (h as i32 + 30);
            root.draw(&Text::new(
                format!("y = {:.0} mm: average | atlas", self.average.y_mm(i)),
                (x0, y0),
                (FONT, 13).into_font(),
            ))
            .map_err(e)?;
            let top = y0 + 18;
            let x1 = x0 + w as i32 + 4;
            root.draw(&Rectangle::new(
                [(x0, top), (x0 + w as i32, top + h as i32)],
                RGBColor(235, 235, 235).filled(),
            ))
            .map_err(e)?;
            root.draw(&Rectangle::new(
                [(x1, top), (x1 + w as i32, top + h as i32)],
                frequency_colour(0.0).filled(),
            ))
            .map_err(e)?;
            let s = self.average.slice(i);
            for px in 0..w {
                for pz in 0..h {
                    let ix = (((px as f64 + 0.5) * sx) as usize).min(nx - 1);
                    let iz = nz - 1 - (((pz as f64 + 0.5) * sz) as usize).min(nz - 1);
                    let c = s[[ix, iz]];
                    if c != 0 {
                        root.draw_pixel((x0 + px as i32, top + pz as i32), &class_colour(c))
                            .map_err(e)?;
                    }
                    // Zero is the panel's background (keeps the SVG small).
                    let f = self.frequency[[ix, i, iz]];
                    if f <= 0.0 {
                        continue;
                    }
                    root.draw_pixel((x1 + px as i32, top + pz as i32), &frequency_colour(f))
                        .map_err(e)?;
                }
            }
            root.draw(&Rectangle::new(
                [(x1, top), (x1 + w as i32, top + h as i32)],
                RGBColor(180, 180, 180),
            ))
            .map_err(e)?;
            let bar = (10.0 / self.average.pixel_mm / sx) as i32;
            root.draw(&PathElement::new(
                vec![
                    (x0 + 4, top + h as i32 - 6),
                    (x0 + 4 + bar, top + h as i32 - 6),
                ],
                BLACK.stroke_width(2),
            ))
            .map_err(e)?;
        }
        let note = format!(
            "Coronal sections of the normalised frame (AMS at y = 0, choana at y = 60 mm); panels {:.0} × {:.0} mm, patient left on the right; bar = 10 mm; {}",
            nx as f64 * self.average.pixel_mm,
            nz as f64 * self.average.pixel_mm,
            self.rule
        );
        let (_, hh) = self.size();
        root.draw(&Text::new(
            note,
            (10, hh as i32 - 22),
            (FONT, 12).into_font(),
        ))
        .map_err(e)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_map_runs_white_to_dark_blue() {
        assert_eq!(frequency_colour(0.0), RGBColor(247, 251, 255));
        assert_eq!(frequency_colour(0.5), RGBColor(107, 174, 214));
        assert_eq!(frequency_colour(1.0), RGBColor(8, 48, 107));
        assert_eq!(frequency_colour(2.0), frequency_colour(1.0));
        // Monotone darkening.
        let lum = |c: RGBColor| c.0 as u32 + c.1 as u32 + c.2 as u32;
        assert!(lum(frequency_colour(0.25)) > lum(frequency_colour(0.75)));
    }
}
