//! Contact sheet: every 5th coronal slice (plane of constant LPS y index) of
//! one phantom — its NasalSeg labels and its passage labels — next to one real
//! NasalSeg case, plus the proportions of both printed as a table.
//!
//! ```text
//! cargo run --release --example contact_sheet -- [OUT.png] [REAL_seg.nrrd] [SUBJECT_INDEX]
//! ```
//! Defaults: `reports/phantom/contact_sheet.png`,
//! `../shared/data/nasalseg/labels/P001_seg.nrrd`, subject 0 (S001) of the
//! demo cohort (seed 2016).

use plotters::prelude::*;
use rhinomorph::phantom::{DEFAULT_GROUPS, GroupSpec, PhantomParams, cohort};
use rhinomorph::report::plot::{FONT, palette, register_fonts, write_png_rgb};
use rhinomorph::volume::Volume;
use std::path::PathBuf;

const MM_PER_PX: f64 = 0.35;
const TILE_MM: f64 = 56.0;
const PER_ROW: usize = 8;

/// Proportions of one label volume, measured identically on phantom and real.
struct Stats {
    ml: [f64; 6],
    /// Median over cavity slices of the x extent of one side (mm).
    side_width_mm: f64,
    /// Median over cavity slices of the z extent of the cavity (mm).
    height_mm: f64,
    /// Median over cavity slices of one side's area (mm²).
    side_csa_mm2: f64,
    /// Median horizontal run length of airway along x (passage width, mm).
    run_x_mm: f64,
    /// Median vertical run length along z (meatus height, mm).
    run_z_mm: f64,
    /// Cavity length along y (mm).
    length_mm: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn stats(seg: &Volume<i32>) -> Stats {
    let s = seg.sizes();
    let sp = seg.geometry.spacing();
    let (dx, dy, dz) = (sp[0].0, sp[1].0, sp[2].0);
    let vox = seg.geometry.voxel_volume().to_ml();
    let mut ml = [0.0; 6];
    for v in seg.data.iter() {
        if (1..=5).contains(v) {
            ml[*v as usize] += vox;
        }
    }
    let (mut widths, mut heights, mut csas, mut rx, mut rz) =
        (vec![], vec![], vec![], vec![], vec![]);
    let mut js = vec![];
    for j in 0..s[1] {
        let mut n = [0usize; 6];
        for k in 0..s[2] {
            for i in 0..s[0] {
                let v = seg.data[[i, j, k]];
                if (0..6).contains(&v) {
                    n[v as usize] += 1;
                }
            }
        }
        if n[3] + n[4] == 0 {
            continue;
        }
        js.push(j);
        // Only slices with both sides well present and no nasopharynx.
        if n[3] < 40 || n[4] < 40 || n[5] > 0 {
            continue;
        }
        for lab in [3, 4] {
            let (mut x0, mut x1, mut z0, mut z1) = (usize::MAX, 0, usize::MAX, 0);
            for k in 0..s[2] {
                for i in 0..s[0] {
                    if seg.data[[i, j, k]] == lab {
                        x0 = x0.min(i);
                        x1 = x1.max(i);
                        z0 = z0.min(k);
                        z1 = z1.max(k);
                    }
                }
            }
            widths.push((x1 - x0 + 1) as f64 * dx);
            heights.push((z1 - z0 + 1) as f64 * dz);
            csas.push(n[lab as usize] as f64 * dx * dz);
        }
        for k in 0..s[2] {
            let mut run = 0;
            for i in 0..=s[0] {
                let inside = i < s[0] && matches!(seg.data[[i, j, k]], 3 | 4);
                if inside {
                    run += 1;
                } else if run > 0 {
                    rx.push(run as f64 * dx);
                    run = 0;
                }
            }
        }
        for i in 0..s[0] {
            let mut run = 0;
            for k in 0..=s[2] {
                let inside = k < s[2] && matches!(seg.data[[i, j, k]], 3 | 4);
                if inside {
                    run += 1;
                } else if run > 0 {
                    rz.push(run as f64 * dz);
                    run = 0;
                }
            }
        }
    }
    let length_mm = match (js.first(), js.last()) {
        (Some(a), Some(b)) => (b - a + 1) as f64 * dy,
        _ => 0.0,
    };
    Stats {
        ml,
        side_width_mm: median(widths),
        height_mm: median(heights),
        side_csa_mm2: median(csas),
        run_x_mm: median(rx),
        run_z_mm: median(rz),
        length_mm,
    }
}

fn seg_colour(v: i32) -> Option<RGBColor> {
    match v {
        1 | 2 => Some(RGBColor(200, 200, 200)),
        3 => Some(palette(0)),
        4 => Some(palette(1)),
        5 => Some(palette(2)),
        _ => None,
    }
}

fn passage_colour(v: i32) -> Option<RGBColor> {
    // Paper Fig. 14 style: inferior dark, middle green, superior blue, common grey.
    let base = match v % 10 {
        1 => RGBColor(40, 40, 40),
        2 => palette(2),
        3 => palette(0),
        4 => palette(3),
        _ => return None,
    };
    match v {
        34 => Some(palette(4)),
        21..=24 => {
            // Left side a little lighter, so sides stay apart in the picture.
            let l = |c: u8| (c as u16 + (255 - c as u16) / 3) as u8;
            Some(RGBColor(l(base.0), l(base.1), l(base.2)))
        }
        _ => Some(base),
    }
}

struct Panel<'a> {
    title: String,
    vol: &'a Volume<i32>,
    colour: fn(i32) -> Option<RGBColor>,
    legend: Vec<(&'static str, RGBColor)>,
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = PathBuf::from(
        args.first()
            .cloned()
            .unwrap_or("reports/phantom/contact_sheet.png".into()),
    );
    let real_path = PathBuf::from(args.get(1).cloned().unwrap_or_else(|| {
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../shared/data/nasalseg/labels/P001_seg.nrrd"
        )
        .into()
    }));
    let index: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(0);
    let groups = GroupSpec::parse_list(DEFAULT_GROUPS)?;
    let specs = cohort::plan(None, &groups, &PhantomParams::default())?;
    let spec = specs
        .get(index)
        .ok_or_else(|| anyhow::anyhow!("no subject {index}"))?;
    let t0 = std::time::Instant::now();
    let subject = cohort::generate_one(spec, 2016);
    eprintln!(
        "generated {} in {:.2} s",
        spec.id,
        t0.elapsed().as_secs_f64()
    );
    let real = rhinomorph::io::read_volume(&real_path, &Default::default())?
        .to_labels()
        .ok_or_else(|| anyhow::anyhow!("{}: not a label volume", real_path.display()))?;
    let to_i32 = |v: &Volume<u8>| Volume {
        data: v.data.mapv(|x| x as i32),
        geometry: v.geometry,
    };
    let ph_seg = to_i32(&subject.rasters.seg);
    let ph_pas = to_i32(&subject.rasters.passages);

    let real_name = real_path
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    println!("| measure | phantom {} | real {} |", spec.id, real_name);
    println!("|---|---|---|");
    let (a, b) = (stats(&ph_seg), stats(&real));
    let names = [
        "",
        "sinus R",
        "sinus L",
        "right cavity (3)",
        "left cavity (4)",
        "nasopharynx (5)",
    ];
    for (l, name) in names.iter().enumerate().skip(3) {
        println!("| volume {name} mL | {:.1} | {:.1} |", a.ml[l], b.ml[l]);
    }
    println!(
        "| volume 3+4 mL | {:.1} | {:.1} |",
        a.ml[3] + a.ml[4],
        b.ml[3] + b.ml[4]
    );
    println!(
        "| cavity length along y (labels 3/4), mm | {:.1} | {:.1} |",
        a.length_mm, b.length_mm
    );
    println!(
        "| median cavity height per slice, mm | {:.1} | {:.1} |",
        a.height_mm, b.height_mm
    );
    println!(
        "| median lateral width of one side, mm | {:.1} | {:.1} |",
        a.side_width_mm, b.side_width_mm
    );
    println!(
        "| median CSA of one side, mm² | {:.0} | {:.0} |",
        a.side_csa_mm2, b.side_csa_mm2
    );
    println!(
        "| median passage width (x runs), mm | {:.2} | {:.2} |",
        a.run_x_mm, b.run_x_mm
    );
    println!(
        "| median meatus height (z runs), mm | {:.2} | {:.2} |",
        a.run_z_mm, b.run_z_mm
    );
    let t = &subject.truth;
    println!(
        "phantom {}: AMS–choana {:.1} mm, deviation {:+.2} mm, conchae {}, congestion {}, asymmetry {:.2}, rotation {:.1}°",
        spec.id,
        t.ams_choana_mm,
        t.features.septal_deviation_mm,
        t.features.conchae,
        t.features.congestion.kind,
        t.features.nasal_cycle_asymmetry,
        t.pose.angle_deg
    );

    let seg_legend = vec![
        ("3 right cavity", palette(0)),
        ("4 left cavity", palette(1)),
        ("5 nasopharynx", palette(2)),
    ];
    let panels = [
        Panel {
            title: format!("phantom {} (seed 2016): labels", spec.id),
            vol: &ph_seg,
            colour: seg_colour,
            legend: seg_legend.clone(),
        },
        Panel {
            title: format!(
                "phantom {}: ground-truth passages (left side lighter)",
                spec.id
            ),
            vol: &ph_pas,
            colour: passage_colour,
            legend: vec![
                ("inferior", RGBColor(40, 40, 40)),
                ("middle", palette(2)),
                ("superior", palette(0)),
                ("common", palette(3)),
                ("nasopharynx", palette(4)),
            ],
        },
        Panel {
            title: format!("real NasalSeg {real_name}: labels (1, 2 = maxillary sinuses, grey)"),
            vol: &real,
            colour: seg_colour,
            legend: seg_legend,
        },
    ];
    let tile_px = (TILE_MM / MM_PER_PX) as u32;
    let caption = 16u32;
    let head = 44u32;
    let rows: Vec<u32> = panels
        .iter()
        .map(|p| (p.vol.sizes()[1].div_ceil(5)).div_ceil(PER_ROW) as u32)
        .collect();
    let w = PER_ROW as u32 * (tile_px + 4) + 16;
    let h: u32 = rows
        .iter()
        .map(|r| head + r * (tile_px + caption + 4))
        .sum::<u32>()
        + 40;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let mut y_off = 0u32;
    let mut captions: Vec<(String, i32, i32, u32, Option<RGBColor>)> = vec![];
    for (p, nrows) in panels.iter().zip(&rows) {
        captions.push((p.title.clone(), 8, y_off as i32 + 8, 20, None));
        let mut lx = 8i32;
        for (name, c) in &p.legend {
            captions.push((name.to_string(), lx, y_off as i32 + 28, 14, Some(*c)));
            lx += 16 + 8 * name.len() as i32;
        }
        let v = p.vol;
        let s = v.sizes();
        let sp = v.geometry.spacing();
        // Centre tiles on the airway's x–z bounding box.
        let (mut x0, mut x1, mut z0, mut z1) = (usize::MAX, 0, usize::MAX, 0);
        for ((i, _, k), val) in v.data.indexed_iter() {
            if (3..=5).contains(val) || *val > 10 {
                x0 = x0.min(i);
                x1 = x1.max(i);
                z0 = z0.min(k);
                z1 = z1.max(k);
            }
        }
        let cx = 0.5 * (x0 + x1) as f64 * sp[0].0;
        let cz = 0.5 * (z0 + z1) as f64 * sp[2].0;
        for (t, j) in (0..s[1]).step_by(5).enumerate() {
            let (r, c) = ((t / PER_ROW) as u32, (t % PER_ROW) as u32);
            let ox = 8 + c * (tile_px + 4);
            let oy = y_off + head + r * (tile_px + caption + 4);
            for py in 0..tile_px {
                for px in 0..tile_px {
                    let xmm = cx - TILE_MM / 2.0 + (px as f64 + 0.5) * MM_PER_PX;
                    let zmm = cz + TILE_MM / 2.0 - (py as f64 + 0.5) * MM_PER_PX;
                    let i = (xmm / sp[0].0).round();
                    let k = (zmm / sp[2].0).round();
                    let col = if i < 0.0 || k < 0.0 || i >= s[0] as f64 || k >= s[2] as f64 {
                        RGBColor(235, 235, 235)
                    } else {
                        (p.colour)(v.data[[i as usize, j, k as usize]])
                            .unwrap_or(RGBColor(250, 250, 250))
                    };
                    let o = (((oy + py) * w + ox + px) * 3) as usize;
                    buf[o] = col.0;
                    buf[o + 1] = col.1;
                    buf[o + 2] = col.2;
                }
            }
            // Tile frame.
            for q in 0..tile_px {
                for (xx, yy) in [
                    (ox + q, oy),
                    (ox + q, oy + tile_px - 1),
                    (ox, oy + q),
                    (ox + tile_px - 1, oy + q),
                ] {
                    let o = ((yy * w + xx) * 3) as usize;
                    buf[o..o + 3].copy_from_slice(&[150, 150, 150]);
                }
            }
            let y_mm = v
                .geometry
                .index_to_world(nalgebra::Vector3::new(0.0, j as f64, 0.0))
                .mm
                .y;
            captions.push((
                format!("j={j}  y={y_mm:.0} mm"),
                ox as i32 + 2,
                (oy + tile_px + 1) as i32,
                12,
                None,
            ));
        }
        y_off += head + nrows * (tile_px + caption + 4);
    }
    captions.push((
        format!(
            "coronal planes of constant LPS y index, every 5th; image x = LPS x (patient right on the left), up = superior; {TILE_MM} mm tiles, {MM_PER_PX} mm/pixel"
        ),
        8,
        y_off as i32 + 10,
        14,
        None,
    ));
    register_fonts();
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        for (text, x, y, size, swatch) in &captions {
            let mut x = *x;
            if let Some(col) = swatch {
                root.draw(&Rectangle::new(
                    [(x, *y + 2), (x + 11, *y + 13)],
                    col.filled(),
                ))?;
                x += 14;
            }
            let font = (FONT, *size as f64).into_font().color(&BLACK);
            root.draw(&Text::new(text.clone(), (x, *y), font))?;
        }
        root.present()?;
    }
    write_png_rgb(&out, w, h, &buf)?;
    eprintln!("wrote {} ({w} × {h})", out.display());
    Ok(())
}
