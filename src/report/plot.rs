//! Shared figure plumbing for plotters: an embedded font (DejaVu Sans, so a
//! fresh machine needs no system fonts), the house style, and atomic SVG + PNG
//! output of the same drawing.

use crate::io::{FileError, FileResult, Problem, atomic};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Once;

/// Font family name registered with plotters.
pub const FONT: &str = "sans-serif";

static REGISTER: Once = Once::new();

/// Registers the embedded DejaVu Sans regular and bold with plotters (idempotent).
pub fn register_fonts() {
    REGISTER.call_once(|| {
        let regular: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        let bold: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans-Bold.ttf");
        plotters::style::register_font(FONT, FontStyle::Normal, regular)
            .unwrap_or_else(|_| panic!("embedded DejaVuSans.ttf is a valid font"));
        plotters::style::register_font(FONT, FontStyle::Bold, bold)
            .unwrap_or_else(|_| panic!("embedded DejaVuSans-Bold.ttf is a valid font"));
    });
}

/// A colour-blind-safe palette (Okabe & Ito 2008), cycled by index.
pub fn palette(i: usize) -> RGBColor {
    const P: [RGBColor; 8] = [
        RGBColor(0, 114, 178),   // blue
        RGBColor(213, 94, 0),    // vermillion
        RGBColor(0, 158, 115),   // bluish green
        RGBColor(204, 121, 167), // reddish purple
        RGBColor(230, 159, 0),   // orange
        RGBColor(86, 180, 233),  // sky blue
        RGBColor(240, 228, 66),  // yellow
        RGBColor(0, 0, 0),       // black
    ];
    P[i % P.len()]
}

/// A figure that can draw itself on any plotters backend.
pub trait Figure {
    /// Logical size in pixels (the PNG is written at this size).
    fn size(&self) -> (u32, u32) {
        (900, 600)
    }
    /// Draws on `root` (already filled white).
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static;
}

/// Draws `figure` twice, to `STEM.svg` and `STEM.png`, each written atomically.
pub fn save_svg_png(stem: &Path, figure: &impl Figure) -> FileResult<[PathBuf; 2]> {
    register_fonts();
    let size = figure.size();
    let svg_path = stem.with_extension("svg");
    let png_path = stem.with_extension("png");
    let content = |p: &Path, e: String| FileError::new(p, Problem::Content(e));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| content(&svg_path, e.to_string()))?;
        figure.draw(&root).map_err(|e| content(&svg_path, e))?;
        root.present()
            .map_err(|e| content(&svg_path, e.to_string()))?;
    }
    let (w, h) = size;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        figure.draw(&root).map_err(|e| content(&png_path, e))?;
        root.present()
            .map_err(|e| content(&png_path, e.to_string()))?;
    }
    atomic::write_bytes(&svg_path, svg.as_bytes())?;
    write_png_rgb(&png_path, w, h, &buf)?;
    Ok([svg_path, png_path])
}

/// Writes an RGB8 buffer as PNG, atomically.
pub fn write_png_rgb(path: &Path, width: u32, height: u32, rgb: &[u8]) -> FileResult<()> {
    let img = image::RgbImage::from_raw(width, height, rgb.to_vec()).ok_or_else(|| {
        FileError::new(
            path,
            Problem::Content("buffer size does not match the image size".into()),
        )
    })?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| FileError::new(path, Problem::Content(e.to_string())))?;
    atomic::write_bytes(path, &bytes)
}

/// A chart on f64 axes, as the line figures draw them.
pub type LineChart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The galleries' header: `root` filled white and `title` bold at 20 px in
/// its top-left corner (the cross-section sheets and the atlas gallery).
pub fn gallery_title<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    root.draw(&Text::new(
        title.to_string(),
        (10, 8),
        (FONT, 20).into_font().style(FontStyle::Bold),
    ))
    .map_err(|e| e.to_string())
}

/// Draws `title` bold in a 60 px band at the top of `root`; returns the rest.
pub fn title_band<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
) -> Result<DrawingArea<DB, plotters::coord::Shift>, String>
where
    DB::ErrorType: 'static,
{
    let (top, rest) = root.split_vertically(60);
    top.draw(&Text::new(
        title.to_string(),
        (20, 18),
        (FONT, 24).into_font().style(FontStyle::Bold),
    ))
    .map_err(|e| e.to_string())?;
    Ok(rest)
}

/// The house mesh: axis descriptions at 17 px, tick labels at 15 px, a light grid.
pub fn draw_mesh<DB: DrawingBackend>(
    chart: &mut LineChart<'_, DB>,
    x_desc: &str,
    y_desc: &str,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| e.to_string())
}

/// The house legend box (15 px labels on translucent white, black border) at `position`.
pub fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut LineChart<'a, DB>,
    position: SeriesLabelPosition,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())
}

/// Draws an `nx × nz` grid of cells into the `w × h` pixel box whose top
/// left is `corner`, nearest neighbour, superior (large z) at the top;
/// `colour(ix, iz)` gives a cell's colour, `None` leaves the background
/// (which keeps an SVG small).
pub fn draw_section<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    corner: (i32, i32),
    (w, h): (u32, u32),
    (nx, nz): (usize, usize),
    colour: impl Fn(usize, usize) -> Option<RGBColor>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let (sx, sz) = (nx as f64 / w as f64, nz as f64 / h as f64);
    for px in 0..w {
        for pz in 0..h {
            let ix = (((px as f64 + 0.5) * sx) as usize).min(nx - 1);
            let iz = nz - 1 - (((pz as f64 + 0.5) * sz) as usize).min(nz - 1);
            if let Some(c) = colour(ix, iz) {
                root.draw_pixel((corner.0 + px as i32, corner.1 + pz as i32), &c)
                    .map_err(|e| e.to_string())?;
            }
        }
    }
    Ok(())
}

/// A scale bar `length_px` long in the lower left of a section panel
/// (`corner`, height `h` px).
pub fn draw_scale_bar<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    corner: (i32, i32),
    h: u32,
    length_px: i32,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let (x0, y) = (corner.0 + 4, corner.1 + h as i32 - 6);
    root.draw(&PathElement::new(
        vec![(x0, y), (x0 + length_px, y)],
        BLACK.stroke_width(2),
    ))
    .map_err(|e| e.to_string())
}
