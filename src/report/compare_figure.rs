//! Figures of `rhinomorph compare` ([`crate::average::compare`]): the
//! airway's Dice and area along the airway, and a gallery of cross-sections
//! with each pixel coloured by which of the two stacks holds it.

use super::plot::{
    FONT, Figure, draw_legend, draw_mesh, draw_scale_bar, draw_section, palette, title_band,
};
use crate::average::compare::StackComparison;
use ndarray::Array2;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Dice (top) and airway area of each stack (bottom) per slice position.
pub struct AgreementFigure<'a> {
    /// Title.
    pub title: String,
    /// Legend names of A and B.
    pub names: [String; 2],
    /// The measurements.
    pub comparison: &'a StackComparison,
}

impl Figure for AgreementFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 900)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
        let rest = title_band(root, &self.title)?;
        let s = &self.comparison.slices;
        let y0 = s.first().map_or(0.0, |v| v.y_mm);
        let y1 = s.last().map_or(1.0, |v| v.y_mm).max(y0 + 1.0);
        let panels = rest.split_evenly((2, 1));
        let x_desc = "distance from AMS, y (mm, normalised frame: AMS–choana = 60 mm)";

        let mut chart = ChartBuilder::on(&panels[0])
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(y0..y1, 0f64..1.0)
            .map_err(e)?;
        draw_mesh(&mut chart, x_desc, "Dice of the airway per slice")?;
        let style = ShapeStyle {
            color: BLACK.to_rgba(),
            filled: false,
            stroke_width: 2,
        };
        // Gaps where neither stack has airway.
        let mut run: Vec<(f64, f64)> = Vec::new();
        let mut runs = Vec::new();
        for v in s {
            match v.dice() {
                Some(d) => run.push((v.y_mm, d)),
                None if !run.is_empty() => runs.push(std::mem::take(&mut run)),
                None => {}
            }
        }
        runs.push(run);
        let total = self.comparison.airway_dice();
        for (k, r) in runs.into_iter().filter(|r| !r.is_empty()).enumerate() {
            let series = chart.draw_series(LineSeries::new(r, style)).map_err(e)?;
            if k == 0 {
                series
                    .label("per slice")
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
            }
        }
        let dashed = ShapeStyle {
            color: palette(1).to_rgba(),
            filled: false,
            stroke_width: 2,
        };
        chart
            .draw_series(DashedLineSeries::new(
                vec![(y0, total), (y1, total)],
                8,
                5,
                dashed,
            ))
            .map_err(e)?
            .label(format!("whole airway: {total:.3}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], dashed));
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;

        let amax = s
            .iter()
            .map(|v| v.area_a_mm2.max(v.area_b_mm2))
            .fold(1.0f64, f64::max);
        let mut chart = ChartBuilder::on(&panels[1])
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(y0..y1, 0f64..amax * 1.05)
            .map_err(e)?;
        draw_mesh(&mut chart, x_desc, "airway area (mm², normalised frame)")?;
        for (k, name) in self.names.iter().enumerate() {
            let style = ShapeStyle {
                color: OVERLAY[k].to_rgba(),
                filled: false,
                stroke_width: 2,
            };
            let pts: Vec<(f64, f64)> = s
                .iter()
                .map(|v| (v.y_mm, if k == 0 { v.area_a_mm2 } else { v.area_b_mm2 }))
                .collect();
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(e)?
                .label(name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    }
}

/// Colours of "A only", "B only" and "both" (Okabe & Ito orange and blue, dark grey).
const OVERLAY: [RGBColor; 3] = [
    RGBColor(230, 159, 0),
    RGBColor(0, 114, 178),
    RGBColor(70, 70, 70),
];

/// Cross-sections coloured by [`crate::average::compare::overlay_codes`].
pub struct OverlayGallery {
    /// Title.
    pub title: String,
    /// Legend names of A and B.
    pub names: [String; 2],
    /// (y mm, per-slice Dice, codes on A's x/z grid) per panel.
    pub panels: Vec<(f64, Option<f64>, Array2<u8>)>,
    /// Pixel size, mm.
    pub pixel_mm: f64,
    /// Panels per row.
    pub per_row: usize,
}

impl OverlayGallery {
    fn panel_px(&self) -> (u32, u32) {
        let (nx, nz) = self.panels.first().map_or((1, 1), |p| p.2.dim());
        let scale = (220.0 / nx as f64).min(2.0);
        ((nx as f64 * scale) as u32, (nz as f64 * scale) as u32)
    }
}

impl Figure for OverlayGallery {
    fn size(&self) -> (u32, u32) {
        let cols = self.per_row.max(1);
        let rows = self.panels.len().max(1).div_ceil(cols);
        let (w, h) = self.panel_px();
        (cols as u32 * (w + 16) + 20, rows as u32 * (h + 34) + 120)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
        super::plot::gallery_title(root, &self.title)?;
        let labels = [
            format!("{} only", self.names[0]),
            format!("{} only", self.names[1]),
            "both".to_string(),
        ];
        let mut x = 10;
        for (k, label) in labels.iter().enumerate() {
            root.draw(&Rectangle::new(
                [(x, 40), (x + 16, 56)],
                OVERLAY[k].filled(),
            ))
            .map_err(e)?;
            root.draw(&Text::new(
                label.clone(),
                (x + 22, 40),
                (FONT, 15).into_font(),
            ))
            .map_err(e)?;
            x += 30 + 9 * label.chars().count() as i32;
        }
        let (w, h) = self.panel_px();
        let cols = self.per_row.max(1);
        for (p, (y_mm, dice, codes)) in self.panels.iter().enumerate() {
            let (nx, nz) = codes.dim();
            let sx = nx as f64 / w as f64;
            let x0 = 10 + (p % cols) as i32 * (w as i32 + 16);
            let y0 = 72 + (p / cols) as i32 * (h as i32 + 34);
            let caption = match dice {
                Some(d) => format!("y = {y_mm:.0} mm, Dice {d:.2}"),
                None => format!("y = {y_mm:.0} mm"),
            };
            root.draw(&Text::new(caption, (x0, y0), (FONT, 14).into_font()))
                .map_err(e)?;
            let top = y0 + 20;
            draw_section(root, (x0, top), (w, h), (nx, nz), |ix, iz| {
                let c = codes[[ix, iz]];
                (c != 0).then(|| OVERLAY[usize::from(c) - 1])
            })?;
            root.draw(&Rectangle::new(
                [(x0, top), (x0 + w as i32, top + h as i32)],
                RGBColor(180, 180, 180),
            ))
            .map_err(e)?;
            draw_scale_bar(root, (x0, top), h, (10.0 / self.pixel_mm / sx) as i32)?;
        }
        let (nx, nz) = self.panels.first().map_or((0, 0), |p| p.2.dim());
        let note = format!(
            "Coronal sections of the normalised frame (AMS at y = 0, choana at y = 60 mm); panels {:.0} × {:.0} mm, patient left on the right; bar = 10 mm",
            nx as f64 * self.pixel_mm,
            nz as f64 * self.pixel_mm,
        );
        let (_, hh) = self.size();
        root.draw(&Text::new(
            note,
            (10, hh as i32 - 24),
            (FONT, 13).into_font(),
        ))
        .map_err(e)?;
        Ok(())
    }
}
