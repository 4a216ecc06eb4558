//! Contact sheet of a coronal slice stack: every k-th cross-section, airway
//! coloured by class (right, left, nasopharynx, unsided air), each panel titled
//! with its position along the airway, with a 10 mm scale bar.

use super::plot::{FONT, Figure, draw_scale_bar, draw_section, palette};
use crate::slice::SliceStack;
use plotters::prelude::*;

/// Contact sheet of `stack`, every `step`-th slice.
pub struct StackSheet<'a> {
    /// The stack.
    pub stack: &'a SliceStack,
    /// Slice step.
    pub step: usize,
    /// Figure title.
    pub title: String,
    /// Panels per row.
    pub columns: usize,
}

impl StackSheet<'_> {
    fn indices(&self) -> Vec<usize> {
        (0..self.stack.len()).step_by(self.step.max(1)).collect()
    }
    fn panel_px(&self) -> (u32, u32) {
        let (nx, _, nz) = self.stack.classes.dim();
        // One pixel per stack pixel, capped so the sheet stays readable.
        let scale = (160.0 / nx as f64).min(1.0);
        ((nx as f64 * scale) as u32, (nz as f64 * scale) as u32)
    }
}

/// Colour of a stack class (1 right, 2 left, 3 nasopharynx, other: grey),
/// shared by the figures that draw cross-sections.
pub(crate) fn class_colour(c: u8) -> RGBColor {
    match c {
        1 => palette(1), // right: vermillion
        2 => palette(0), // left: blue
        3 => palette(2), // nasopharynx: green
        _ => palette(7),
    }
}

impl Figure for StackSheet<'_> {
    fn size(&self) -> (u32, u32) {
        let n = self.indices().len().max(1);
        let rows = n.div_ceil(self.columns.max(1));
        let (w, h) = self.panel_px();
        (
            self.columns as u32 * (w + 10) + 20,
            rows as u32 * (h + 30) + 90,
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
        draw_class_legend(
            root,
            &[
                (1, "right cavity"),
                (2, "left cavity"),
                (3, "nasopharynx"),
                (4, "airway (side unknown)"),
            ],
            190,
        )?;
        let (w, h) = self.panel_px();
        let (nx, _, nz) = self.stack.classes.dim();
        let sx = nx as f64 / w as f64;
        for (p, &i) in self.indices().iter().enumerate() {
            let col = (p % self.columns) as i32;
            let row = (p / self.columns) as i32;
            let x0 = 10 + col * (w as i32 + 10);
            let y0 = 70 + row * (h as i32 + 30);
            root.draw(&Text::new(
                format!("y = {:.0} mm", self.stack.y_mm(i)),
                (x0, y0),
                (FONT, 13).into_font(),
            ))
            .map_err(e)?;
            let top = y0 + 18;
            root.draw(&Rectangle::new(
                [(x0, top), (x0 + w as i32, top + h as i32)],
                RGBColor(235, 235, 235).filled(),
            ))
            .map_err(e)?;
            let s = self.stack.slice(i);
            draw_section(root, (x0, top), (w, h), (nx, nz), |ix, iz| {
                (s[[ix, iz]] != 0).then(|| class_colour(s[[ix, iz]]))
            })?;
            // 10 mm scale bar.
            draw_scale_bar(root, (x0, top), h, (10.0 / self.stack.pixel_mm / sx) as i32)?;
        }
        let note = format!(
            "Coronal sections of the normalised frame (AMS at y = 0, choana at y = 60 mm); panels {:.0} × {:.0} mm, patient left on the right; bar = 10 mm",
            nx as f64 * self.stack.pixel_mm,
            nz as f64 * self.stack.pixel_mm
        );
        let (_, hh) = self.size();
        root.draw(&Text::new(
            note,
            (10, hh as i32 - 20),
            (FONT, 12).into_font(),
        ))
        .map_err(e)?;
        Ok(())
    }
}

/// The class legend of a cross-section figure: a swatch and a name per
/// class, `spacing` pixels apart, in the row below the title.
pub(crate) fn draw_class_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    classes: &[(u8, &str)],
    spacing: i32,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    for (i, (c, name)) in classes.iter().enumerate() {
        let x = 10 + i as i32 * spacing;
        root.draw(&Rectangle::new(
            [(x, 40), (x + 14, 54)],
            class_colour(*c).filled(),
        ))
        .map_err(e)?;
        root.draw(&Text::new(
            name.to_string(),
            (x + 20, 40),
            (FONT, 14).into_font(),
        ))
        .map_err(e)?;
    }
    Ok(())
}
