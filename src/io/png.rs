//! PNG images as binary masks (via the `image` crate).
//!
//! Reading: any PNG colour type and bit depth; a pixel is foreground when any
//! colour channel is non-zero (alpha is ignored). Writing: 8-bit greyscale,
//! 255 = foreground, 0 = background. Images are [`Image<bool>`] of shape
//! `(width, height)`, indexed `[[column, row]]`, with unit geometry.

use super::atomic::write_with;
use super::error::{FileError, FileResult, Problem};
use super::limits::ReadLimits;
use crate::volume::{Geometry2, Image};
use image::ImageDecoder;
use std::path::Path;

/// Reads a PNG file as a mask.
pub fn read(path: impl AsRef<Path>, limits: &ReadLimits) -> FileResult<Image<bool>> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| FileError::new(path, e))?;
    decode(&bytes, limits).map_err(|p| FileError::new(path, p))
}

fn bad(e: impl std::fmt::Display) -> Problem {
    Problem::Format {
        format: "PNG",
        message: e.to_string(),
    }
}

/// Decodes PNG bytes as a mask.
pub fn decode(bytes: &[u8], limits: &ReadLimits) -> Result<Image<bool>, Problem> {
    let decoder = image::codecs::png::PngDecoder::new(std::io::Cursor::new(bytes)).map_err(bad)?;
    let (w, h) = decoder.dimensions();
    let claimed = w as u128 * h as u128;
    if claimed > limits.max_voxels as u128 {
        return Err(Problem::TooLarge {
            claimed,
            limit: limits.max_voxels,
        });
    }
    let img = image::DynamicImage::from_decoder(decoder).map_err(bad)?;
    let rgb = img.into_rgb16();
    let samples: Vec<bool> = rgb.pixels().map(|p| p.0.iter().any(|&c| c != 0)).collect();
    Ok(
        Image::from_file_order([w as usize, h as usize], samples, Geometry2::unit())
            .expect("sample count matches the sizes"),
    )
}

/// Encodes a mask as an 8-bit greyscale PNG.
pub fn encode(image: &Image<bool>) -> Result<Vec<u8>, Problem> {
    let (w, h) = image.data.dim();
    let (w32, h32) = (
        u32::try_from(w).map_err(|_| Problem::Content("image too wide for PNG".into()))?,
        u32::try_from(h).map_err(|_| Problem::Content("image too tall for PNG".into()))?,
    );
    let buf = image::GrayImage::from_fn(w32, h32, |i, j| {
        image::Luma([if image.data[[i as usize, j as usize]] {
            255
        } else {
            0
        }])
    });
    let mut out = std::io::Cursor::new(Vec::new());
    buf.write_to(&mut out, image::ImageFormat::Png)
        .map_err(bad)?;
    Ok(out.into_inner())
}

/// Writes a mask as PNG, atomically.
pub fn write(path: impl AsRef<Path>, image: &Image<bool>) -> FileResult<()> {
    let path = path.as_ref();
    let bytes = encode(image).map_err(|p| FileError::new(path, p))?;
    write_with(path, |w| std::io::Write::write_all(w, &bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_nonzero_is_foreground() {
        let img = Image::from_file_order(
            [3, 2],
            vec![true, false, false, false, false, true],
            Geometry2::unit(),
        )
        .unwrap();
        let back = decode(&encode(&img).unwrap(), &ReadLimits::default()).unwrap();
        assert_eq!(back, img);
        // An RGB image with a faint red pixel: foreground.
        let mut rgb = image::RgbImage::new(2, 1);
        rgb.put_pixel(1, 0, image::Rgb([1, 0, 0]));
        let mut bytes = std::io::Cursor::new(Vec::new());
        rgb.write_to(&mut bytes, image::ImageFormat::Png).unwrap();
        let m = decode(&bytes.into_inner(), &ReadLimits::default()).unwrap();
        assert_eq!(m.data.iter().copied().collect::<Vec<_>>(), [false, true]);
    }

    #[test]
    fn bad_bytes_and_limits() {
        assert!(
            decode(b"not a png", &ReadLimits::default())
                .unwrap_err()
                .to_string()
                .contains("PNG")
        );
        let img = Image::from_file_order([4, 4], vec![false; 16], Geometry2::unit()).unwrap();
        let tiny = ReadLimits {
            max_voxels: 8,
            ..Default::default()
        };
        assert!(matches!(
            decode(&encode(&img).unwrap(), &tiny),
            Err(Problem::TooLarge { .. })
        ));
    }
}
