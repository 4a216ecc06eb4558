//! `rhinomorph skeleton IMAGE --out OUT [--method skimage|zhang-suen]`: the
//! skeleton of one 2-D binary image, written in the input's format.

use super::GlobalArgs;
use crate::io::{self, FileError, Problem};
use crate::skeleton::{Method, thin};
use crate::volume::{AnyImage, Image, Raster};
use clap::Args;
use std::path::{Path, PathBuf};

/// Arguments of `skeleton`.
#[derive(Debug, Args)]
pub struct SkeletonArgs {
    /// A 2-D binary image: .pbm (P1 or P4), .png (non-zero = foreground) or a
    /// 2-D .nrrd/.nhdr (non-zero = foreground).
    pub image: PathBuf,
    /// Where to write the skeleton, in the same format as the input.
    #[arg(long, value_name = "OUT")]
    pub out: PathBuf,
    /// Thinning algorithm.
    #[arg(long, value_enum, default_value_t = Method::Skimage)]
    pub method: Method,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Pbm,
    Png,
    Nrrd,
}

fn format_of(path: &Path) -> Option<Format> {
    let name = path.file_name()?.to_string_lossy().to_ascii_lowercase();
    if name.ends_with(".pbm") {
        Some(Format::Pbm)
    } else if name.ends_with(".png") {
        Some(Format::Png)
    } else if name.ends_with(".nrrd") || name.ends_with(".nhdr") {
        Some(Format::Nrrd)
    } else {
        None
    }
}

/// Runs `skeleton`.
pub fn run(global: &GlobalArgs, args: SkeletonArgs) -> anyhow::Result<()> {
    let limits = global.limits();
    let unsupported = |p: &Path| {
        FileError::new(
            p,
            Problem::Unsupported("file type (use .pbm, .png, .nrrd or .nhdr)".into()),
        )
    };
    let format = format_of(&args.image).ok_or_else(|| unsupported(&args.image))?;
    let out_format = format_of(&args.out).ok_or_else(|| unsupported(&args.out))?;
    if out_format != format {
        return Err(FileError::new(
            &args.out,
            Problem::Unsupported(format!(
                "output format {out_format:?}: the skeleton is written in the input's format ({format:?})"
            )),
        )
        .into());
    }
    let mask: Image<bool> = match format {
        Format::Pbm => io::pbm::read(&args.image, &limits)?,
        Format::Png => io::png::read(&args.image, &limits)?,
        Format::Nrrd => io::read_raster(&args.image, &limits)?
            .into_image()
            .map_err(|e| FileError::new(&args.image, e))?
            .to_mask(),
    };
    let skeleton = Image {
        data: thin(mask.data.view(), args.method),
        geometry: mask.geometry,
    };
    match format {
        Format::Pbm => io::pbm::write(&args.out, &skeleton)?,
        Format::Png => io::png::write(&args.out, &skeleton)?,
        Format::Nrrd => {
            let img = Image {
                data: skeleton.data.mapv(u8::from),
                geometry: skeleton.geometry,
            };
            io::nrrd::write(
                &args.out,
                &Raster::Image(AnyImage::U8(img)),
                &io::nrrd::WriteOptions::default(),
            )?
        }
    }
    if !global.quiet {
        let n = skeleton.data.iter().filter(|&&b| b).count();
        eprintln!(
            "{}: {} skeleton pixels ({}) -> {}",
            args.image.display(),
            n,
            args.method.name(),
            args.out.display()
        );
    }
    Ok(())
}
