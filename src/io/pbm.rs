//! Netpbm bitmaps (PBM): plain `P1` and raw `P4` read, plain `P1` written.
//!
//! Format (netpbm.sourceforge.net/doc/pbm.html): magic, width, height
//! (whitespace separated, `#` comments to the end of the line), then the
//! raster row by row, top to bottom; `1` is black = foreground. `P1` holds
//! one ASCII `0`/`1` per pixel (whitespace optional between them); `P4`
//! packs each row into bytes, most significant bit first, rows padded to a
//! whole byte. Images come back as [`Image<bool>`] of shape `(width,
//! height)`, indexed `[[column, row]]`, with unit geometry.

use super::atomic::write_bytes;
use super::error::{FileError, FileResult, Problem};
use super::limits::ReadLimits;
use crate::volume::{Geometry2, Image};
use std::path::Path;

fn bad(message: impl Into<String>) -> Problem {
    Problem::Format {
        format: "PBM",
        message: message.into(),
    }
}

/// Reads a PBM file (`P1` or `P4`).
pub fn read(path: impl AsRef<Path>, limits: &ReadLimits) -> FileResult<Image<bool>> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| FileError::new(path, e))?;
    decode(&bytes, limits).map_err(|p| FileError::new(path, p))
}

struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl Cursor<'_> {
    fn skip_space_and_comments(&mut self) {
        while self.at < self.b.len() {
            match self.b[self.at] {
                b'#' => {
                    while self.at < self.b.len()
                        && self.b[self.at] != b'\n'
                        && self.b[self.at] != b'\r'
                    {
                        self.at += 1;
                    }
                }
                c if c.is_ascii_whitespace() => self.at += 1,
                _ => break,
            }
        }
    }
    fn number(&mut self, field: &str) -> Result<usize, Problem> {
        self.skip_space_and_comments();
        let start = self.at;
        while self.at < self.b.len() && self.b[self.at].is_ascii_digit() {
            self.at += 1;
        }
        let text = std::str::from_utf8(&self.b[start..self.at]).unwrap_or("");
        if text.is_empty() {
            return Err(Problem::Field {
                field: field.into(),
                message: "expected a positive integer".into(),
            });
        }
        let v: usize = text.parse().map_err(|_| Problem::Field {
            field: field.into(),
            message: format!("`{text}` is too large"),
        })?;
        if v == 0 {
            return Err(Problem::Field {
                field: field.into(),
                message: "must be at least 1".into(),
            });
        }
        Ok(v)
    }
}

/// Decodes the bytes of a PBM file.
pub fn decode(bytes: &[u8], limits: &ReadLimits) -> Result<Image<bool>, Problem> {
    if bytes.len() < 2 || bytes[0] != b'P' || !matches!(bytes[1], b'1' | b'4') {
        return Err(bad("the file does not start with the magic `P1` or `P4`"));
    }
    let raw = bytes[1] == b'4';
    let mut c = Cursor { b: bytes, at: 2 };
    let width = c.number("width")?;
    let height = c.number("height")?;
    let claimed = width as u128 * height as u128;
    if claimed > limits.max_voxels as u128 {
        return Err(Problem::TooLarge {
            claimed,
            limit: limits.max_voxels,
        });
    }
    let mut samples = Vec::new();
    if raw {
        // Exactly one whitespace byte ends the header.
        if c.at >= bytes.len() || !bytes[c.at].is_ascii_whitespace() {
            return Err(bad("no whitespace after the height"));
        }
        c.at += 1;
        let row_bytes = width.div_ceil(8);
        let need = row_bytes * height;
        let data = &bytes[c.at..];
        if data.len() < need {
            return Err(Problem::Truncated {
                expected: need as u64,
                actual: data.len() as u64,
            });
        }
        if data.len() > need {
            return Err(Problem::TooMuchData {
                expected: need as u64,
            });
        }
        // Allocated only once the data are known to fill the claim.
        samples.reserve_exact(width * height);
        for row in data.chunks_exact(row_bytes) {
            for i in 0..width {
                samples.push(row[i / 8] & (0x80 >> (i % 8)) != 0);
            }
        }
    } else {
        let need = width * height;
        // Plain pixels take at least one byte each: reserve no more than the file holds.
        samples.reserve_exact(need.min(bytes.len() - c.at));
        while samples.len() < need {
            c.skip_space_and_comments();
            match bytes.get(c.at) {
                Some(b'0') => samples.push(false),
                Some(b'1') => samples.push(true),
                Some(&other) => {
                    return Err(bad(format!(
                        "pixel {} is `{}`, expected 0 or 1",
                        samples.len() + 1,
                        other.escape_ascii()
                    )));
                }
                None => {
                    return Err(Problem::Truncated {
                        expected: need as u64,
                        actual: samples.len() as u64,
                    });
                }
            }
            c.at += 1;
        }
        c.skip_space_and_comments();
        if c.at < bytes.len() {
            return Err(Problem::TooMuchData {
                expected: need as u64,
            });
        }
    }
    Ok(
        Image::from_file_order([width, height], samples, Geometry2::unit())
            .expect("sample count matches the sizes"),
    )
}

/// Encodes an image as plain `P1` without comments, lines of at most 70 characters.
pub fn encode(image: &Image<bool>) -> Vec<u8> {
    let (w, h) = image.data.dim();
    let mut out = format!("P1\n{w} {h}\n").into_bytes();
    for j in 0..h {
        for chunk in (0..w).collect::<Vec<_>>().chunks(70) {
            out.extend(
                chunk
                    .iter()
                    .map(|&i| if image.data[[i, j]] { b'1' } else { b'0' }),
            );
            out.push(b'\n');
        }
    }
    out
}

/// Writes an image as plain `P1`, atomically.
pub fn write(path: impl AsRef<Path>, image: &Image<bool>) -> FileResult<()> {
    write_bytes(path.as_ref(), &encode(image))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_and_raw_decode_the_same_picture() {
        let plain = b"P1\n# a comment\n10 2\n1000000001\n01 0000 0010\n";
        let a = decode(plain, &ReadLimits::default()).unwrap();
        assert_eq!(a.data.dim(), (10, 2));
        assert!(a.data[[0, 0]] && a.data[[9, 0]] && a.data[[1, 1]] && a.data[[8, 1]]);
        assert_eq!(a.data.iter().filter(|&&b| b).count(), 4);
        let mut raw = b"P4\n10 2\n".to_vec();
        raw.extend([0b1000_0000, 0b0100_0000, 0b0100_0000, 0b1000_0000]);
        let b = decode(&raw, &ReadLimits::default()).unwrap();
        assert_eq!(a, b);
        // Round trip through the writer.
        let again = decode(&encode(&a), &ReadLimits::default()).unwrap();
        assert_eq!(again, a);
        assert!(!encode(&a).contains(&b'#'));
    }

    #[test]
    fn long_rows_wrap_at_70() {
        let img = Image::from_file_order([150, 1], vec![true; 150], Geometry2::unit()).unwrap();
        let text = String::from_utf8(encode(&img)).unwrap();
        let lens: Vec<usize> = text.lines().skip(2).map(str::len).collect();
        assert_eq!(lens, [70, 70, 10]);
    }

    #[test]
    fn bad_files_say_what_is_wrong() {
        let l = ReadLimits::default();
        let e = |b: &[u8]| decode(b, &l).unwrap_err().to_string();
        assert!(e(b"P2\n1 1\n0").contains("magic"));
        assert!(e(b"P1\n0 1\n").contains("width"));
        assert!(e(b"P1\n2 x\n").contains("height"));
        assert!(e(b"P1\n2 2\n1 0 1").contains("truncated"));
        assert!(e(b"P1\n1 1\n2").contains("expected 0 or 1"));
        assert!(e(b"P1\n1 1\n1 1").contains("more than"));
        assert!(e(b"P4\n9 1\n\x00").contains("truncated"));
        let tiny = ReadLimits {
            max_voxels: 10,
            ..Default::default()
        };
        assert!(
            decode(b"P1\n4 4\n", &tiny)
                .unwrap_err()
                .to_string()
                .contains("limit")
        );
        let err = read("/nonexistent/x.pbm", &l).unwrap_err().to_string();
        assert!(err.contains("/nonexistent/x.pbm"), "{err}");
    }
}
