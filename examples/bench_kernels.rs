//! Timings of rhinomorph's kernels on the real inputs of `analyses/bench/peers.py`,
//! with a chosen rayon pool size, as JSON on stdout (best of `--repeat` runs),
//! and the inputs and outputs of every kernel written as raw little-endian
//! arrays (C order of the shapes given in the JSON) under `--out`, so that the
//! Python peers run on exactly the same arrays and their results can be compared
//! pixel by pixel.
//!
//! ```text
//! cargo run --release --example bench_kernels -- --threads 1 --repeat 5 --out target/bench-peers \
//!     [--shared ../shared] [--average target/bench-average/stacks/average.nrrd] [--ops edt,open,...]
//! ```
//!
//! Operations (`--ops`, default all):
//! - `edt`: exact anisotropic squared EDT + square root of the CT air mask of
//!   P001 (HU < −400, 153 × 205 × 52 at 0.586 × 0.586 × 1.5 mm): distance of every
//!   voxel to the nearest air voxel (= `scipy.ndimage.distance_transform_edt(~air)`).
//! - `open`: opening of the same air mask by a 10 mm ball, border = foreground.
//! - `thin_horse`: thinning of the scikit-image horse, scikit-image table and
//!   Zhang–Suen table.
//! - `thin_stack`: thinning of every slice of P001's coronal stack (default slice
//!   grid), rayon over slices.
//! - `marching`: the iso-surface (marching cubes, and as
//!   `marching_tetrahedra` the tetrahedra it replaced, timed interleaved) of
//!   the signed-distance field of the average stack as `surface_from_stack`
//!   builds it, and the
//!   whole `surface_from_stack` (field, iso-surface, components, Taubin smoothing,
//!   checks); `marching_kernel`: the two iso-surfaces only.
//! - `tps_warp`: TPS fit (40-ish control points) + backward warp of one slice
//!   (P044 at y = 30 mm onto P001's grid), map evaluated at every pixel (step 1)
//!   and every 4th pixel (step 4, what `average` does).
//! - `tps_rpm`: TPS-RPM of P001's symmetrised template slices to P044's
//!   skeleton points, at y = 30 mm (one pair) and at every 5 mm (rayon over pairs).
//!
//! The kernels are serial (parallelism is over subjects and slices): with
//! `--threads 2` only the batch operations (`thin_stack`, `tps_rpm` over pairs)
//! use the second thread.

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use rhinomorph::average::run::stack_grid;
use rhinomorph::average::warp::{SliceImage, warp_classes};
use rhinomorph::io::{self, ReadLimits, pbm};
use rhinomorph::pipeline::prepare::{Input, Prepared, prepare, read_stack_scaled};
use rhinomorph::prep::edt::squared_edt;
use rhinomorph::prep::morph::{self, BorderMode};
use rhinomorph::register::{Deformation, RegisterParams, Tps2, decimate, register};
use rhinomorph::skeleton::{Method, Side, SkeletonParams, slice_geometry, thin};
use rhinomorph::slice::SliceStack;
use rhinomorph::surface::{SurfaceParams, cubes, cut_slices, field, marching, surface_from_stack};
use rhinomorph::template::{TemplateParams, TemplateSlice, symmetrise};
use rhinomorph::volume::Geometry;
use serde_json::{Value, json};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

struct Args {
    threads: usize,
    repeat: usize,
    out: PathBuf,
    shared: PathBuf,
    average: PathBuf,
    ops: Vec<String>,
}

fn args() -> Result<Args> {
    let mut a = Args {
        threads: 1,
        repeat: 5,
        out: PathBuf::from("target/bench-peers"),
        shared: PathBuf::from("../shared"),
        average: PathBuf::from("target/bench-average/stacks/average.nrrd"),
        ops: [
            "edt",
            "open",
            "thin_horse",
            "thin_stack",
            "marching",
            "tps_warp",
            "tps_rpm",
        ]
        .map(String::from)
        .to_vec(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let mut v = || it.next().with_context(|| format!("{k} needs a value"));
        match k.as_str() {
            "--threads" => a.threads = v()?.parse()?,
            "--repeat" => a.repeat = v()?.parse()?,
            "--out" => a.out = v()?.into(),
            "--shared" => a.shared = v()?.into(),
            "--average" => a.average = v()?.into(),
            "--ops" => a.ops = v()?.split(',').map(String::from).collect(),
            _ => bail!("unknown argument {k} (see the doc comment of examples/bench_kernels.rs)"),
        }
    }
    if a.threads == 0 || a.repeat == 0 {
        bail!("--threads and --repeat must be ≥ 1");
    }
    Ok(a)
}

/// Best of `n` runs, seconds, all runs, and the last result.
fn best<T>(n: usize, mut f: impl FnMut() -> T) -> (f64, Vec<f64>, T) {
    let mut times = Vec::with_capacity(n);
    let mut out = None;
    for _ in 0..n {
        let t = Instant::now();
        let r = f();
        times.push(t.elapsed().as_secs_f64());
        out = Some(std::hint::black_box(r));
    }
    let b = times.iter().cloned().fold(f64::INFINITY, f64::min);
    (b, times, out.unwrap())
}

fn write_raw<T: Copy>(path: &Path, data: impl IntoIterator<Item = T>, bytes: fn(T) -> Vec<u8>) {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    for v in data {
        w.write_all(&bytes(v)).unwrap();
    }
}

fn write_bool(path: &Path, data: impl IntoIterator<Item = bool>) {
    write_raw(path, data, |b| vec![b as u8]);
}

fn write_f64(path: &Path, data: impl IntoIterator<Item = f64>) {
    write_raw(path, data, |v| v.to_le_bytes().to_vec());
}

fn result(op: &str, input: &str, t: (f64, Vec<f64>), extra: Value) -> Value {
    let mut v = json!({"op": op, "input": input, "best_s": t.0, "runs_s": t.1});
    if let (Value::Object(m), Value::Object(e)) = (&mut v, extra) {
        m.extend(e);
    }
    v
}

fn prep(id: &str, shared: &Path, dir: &Path) -> Result<Prepared> {
    let p = shared.join(format!("data/nasalseg/labels/{id}_seg.nrrd"));
    prepare(
        id,
        &p,
        Input::Labels(Default::default()),
        &Default::default(),
        &SkeletonParams::default(),
        dir,
        &ReadLimits::default(),
        None,
    )
}

fn main() -> Result<()> {
    let a = args()?;
    let need = a.shared.join("data/nasalseg/ct/P001_img.nrrd");
    if !need.exists() {
        eprintln!("SKIPPED: {} is absent (give --shared)", need.display());
        return Ok(());
    }
    std::fs::create_dir_all(&a.out)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads)
        .build()?;
    let results = pool.install(|| run(&a))?;
    let out = json!({
        "threads": a.threads,
        "repeat": a.repeat,
        "results": results,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}

fn run(a: &Args) -> Result<Vec<Value>> {
    let mut res = Vec::new();
    let has = |op: &str| a.ops.iter().any(|o| o == op);
    let o = |name: &str| a.out.join(name);
    let n = a.repeat;

    if has("edt") || has("open") {
        let ct = io::read_volume(
            a.shared.join("data/nasalseg/ct/P001_img.nrrd"),
            &ReadLimits::default(),
        )?
        .to_f32();
        let s = ct.geometry.spacing();
        let sp = [s[0].0, s[1].0, s[2].0];
        let air = ct.data.mapv(|hu| hu < -400.0);
        let shape = air.shape().to_vec();
        write_bool(&o("ct_air_P001.u8"), air.iter().copied());
        let meta = json!({"shape": shape, "spacing_mm": sp, "file": "ct_air_P001.u8"});
        if has("edt") {
            let (b, runs, d) = best(n, || squared_edt(&air, sp).mapv_into(f64::sqrt));
            write_f64(&o("edt_P001.f64"), d.iter().copied());
            let mut m = meta.clone();
            m["output"] = json!("edt_P001.f64");
            m["voxels"] = json!(air.len());
            res.push(result("edt", "P001 CT air (HU<-400)", (b, runs), m));
        }
        if has("open") {
            let (b, runs, op) = best(n, || morph::open(&air, sp, 10.0, BorderMode::Foreground));
            write_bool(&o("open_P001.u8"), op.iter().copied());
            let mut m = meta.clone();
            m["output"] = json!("open_P001.u8");
            m["radius_mm"] = json!(10.0);
            m["voxels_open"] = json!(op.iter().filter(|&&v| v).count());
            res.push(result("open", "P001 CT air (HU<-400)", (b, runs), m));
        }
    }

    if has("thin_horse") {
        let img = pbm::read(
            a.shared.join("reference-data/skimage-horse/horse.pbm"),
            &ReadLimits::default(),
        )?;
        let (nc, nr) = img.data.dim();
        // Written as image[row, column] (scikit-image's layout).
        write_bool(&o("horse.u8"), img.data.t().iter().copied());
        for method in [Method::Skimage, Method::ZhangSuen] {
            let (b, runs, s) = best(n.max(20), || thin(img.data.view(), method));
            let f = format!("horse_thin_{}.u8", method.name());
            write_bool(&o(&f), s.t().iter().copied());
            res.push(result(
                &format!("thin_{}", method.name()),
                "horse 400x328",
                (b, runs),
                json!({"shape": [nr, nc], "file": "horse.u8", "output": f,
                       "pixels": s.iter().filter(|&&v| v).count()}),
            ));
        }
    }

    let work = a.out.join("cache");
    std::fs::create_dir_all(&work)?;
    let need_pair = has("thin_stack") || has("tps_warp") || has("tps_rpm");
    let pair = if need_pair {
        let pa = prep("P001", &a.shared, &work)?;
        let pb = prep("P044", &a.shared, &work)?;
        let sa = read_stack_scaled(&pa.stack_path)?.0;
        let sb = read_stack_scaled(&pb.stack_path)?.0;
        Some((pa, pb, sa, sb))
    } else {
        None
    };

    if has("thin_stack") {
        let (_, _, sa, _) = pair.as_ref().unwrap();
        let masks: Vec<_> = (0..sa.len())
            .map(|i| sa.slice(i).mapv(|c| c != 0))
            .collect();
        let (nx, _, nz) = sa.classes.dim();
        write_bool(
            &o("stack_P001.u8"),
            masks
                .iter()
                .flat_map(|m| m.t().iter().copied().collect::<Vec<_>>()),
        );
        for method in [Method::Skimage, Method::ZhangSuen] {
            let (b, runs, s) = best(n, || {
                masks
                    .par_iter()
                    .map(|m| thin(m.view(), method))
                    .collect::<Vec<_>>()
            });
            let f = format!("stack_P001_thin_{}.u8", method.name());
            write_bool(
                &o(&f),
                s.iter()
                    .flat_map(|m| m.t().iter().copied().collect::<Vec<_>>()),
            );
            res.push(result(
                &format!("thin_stack_{}", method.name()),
                &format!("P001 coronal stack {} slices {nx}x{nz}", masks.len()),
                (b, runs),
                json!({"shape": [masks.len(), nz, nx], "file": "stack_P001.u8", "output": f,
                       "pixels": s.iter().map(|m| m.iter().filter(|&&v| v).count()).sum::<usize>()}),
            ));
        }
    }

    if has("marching") || has("marching_kernel") {
        if !a.average.exists() {
            eprintln!(
                "marching: {} is absent (run analyses/bench/average_hyperfine.sh or give --average); skipped",
                a.average.display()
            );
        } else {
            let (stack, ams) = read_stack_scaled(&a.average)?;
            let p = SurfaceParams::default();
            res.extend(marching_bench(&stack, ams, &p, n, &o)?);
        }
    }
    if has("marching") && a.average.exists() {
        let (stack, ams) = read_stack_scaled(&a.average)?;
        let p = SurfaceParams::default();
        let (b, runs, s) = best(1, || surface_from_stack(&stack, ams, &p));
        let s = s?;
        res.push(result(
            "surface_from_stack",
            "average of the 27 NasalSeg cases",
            (b, runs),
            json!({"triangles": s.mesh.faces().len(), "vertices": s.mesh.vertices().len()}),
        ));
    }

    if has("tps_warp") || has("tps_rpm") {
        let (pa, pb, sa, sb) = pair.as_ref().unwrap();
        let rp = RegisterParams::default();
        let at = |s: &SliceStack, y: f64| (0..s.len()).find(|&i| (s.y_mm(i) - y).abs() < 1e-6);
        let template = |y: f64| -> Option<TemplateSlice> {
            let ia = at(sa, y)?;
            TemplateSlice::build(
                symmetrise(sa.classes.index_axis(ndarray::Axis(1), ia), Side::Right),
                &slice_geometry(sa),
                y,
                &SkeletonParams::default(),
                &TemplateParams::default(),
                rp.point_spacing_mm,
                rp.min_thickness_mm,
            )
            .ok()
        };
        let target = |y: f64| -> Option<Vec<[f64; 2]>> {
            let s = pb.skeleton.iter().find(|s| (s.y_mm - y).abs() < 1e-6)?;
            let t: Vec<([f64; 2], ())> = s.points.iter().map(|p| (p.xz, ())).collect();
            let t: Vec<[f64; 2]> = decimate(&t, rp.point_spacing_mm)
                .into_iter()
                .map(|p| p.0)
                .collect();
            (t.len() >= 3).then_some(t)
        };
        let d = Deformation::Tps { lambda: rp.lambda };
        let _ = pa;
        // The study's λ (labels without a suffix), and two of the overlap
        // study's smaller λ: a softer spline fits closer (error vs pycpd).
        for lambda in [rp.lambda, 1.0, 0.1].into_iter().filter(|_| has("tps_rpm")) {
            let d = Deformation::Tps { lambda };
            let suffix = if lambda == rp.lambda {
                String::new()
            } else {
                format!(", lambda {lambda}")
            };
            let ys: Vec<f64> = (1..=11).map(|i| 5.0 * i as f64).collect();
            let pairs: Vec<(f64, TemplateSlice, Vec<[f64; 2]>)> = ys
                .iter()
                .filter_map(|&y| Some((y, template(y)?, target(y)?)))
                .filter(|(_, t, _)| t.points.spline.is_ok())
                .collect();
            let one: Vec<_> = pairs.iter().filter(|p| p.0 == 30.0).collect();
            for (label, set) in [
                (format!("P001 sym -> P044 y=30mm{suffix}"), one),
                (
                    format!("P001 sym -> P044 y=5..55mm every 5mm{suffix}"),
                    pairs.iter().collect(),
                ),
            ] {
                let (b, runs, regs) = best(n, || {
                    set.par_iter()
                        .map(|(_, t, x)| register(&t.points, x, d, &rp.rpm))
                        .collect::<Vec<_>>()
                });
                let mut out = Vec::new();
                for ((y, t, x), r) in set.iter().zip(&regs) {
                    let warped = match Tps2::fit(&t.points.control, &r.control, 0.0) {
                        Ok(m) => t.points.points.iter().map(|&p| m.apply(p)).collect(),
                        Err(_) => vec![],
                    };
                    out.push(json!({
                        "y_mm": y, "template": t.points.points, "control": t.points.control,
                        "target": x, "warped": warped, "deformed_control": r.control,
                        "mean_dist_mm": r.mean_dist_mm, "iterations": r.iterations,
                        "converged": r.converged,
                    }));
                }
                let f = format!(
                    "rpm_{}{}.json",
                    if set.len() == 1 { "one" } else { "pairs" },
                    if suffix.is_empty() {
                        String::new()
                    } else {
                        format!("_lambda{lambda}")
                    }
                );
                std::fs::write(o(&f), serde_json::to_string(&out)?)?;
                res.push(result(
                    "tps_rpm",
                    &label,
                    (b, runs),
                    json!({"pairs": set.len(), "output": f, "lambda": lambda,
                           "mean_dist_mm": regs.iter().map(|r| r.mean_dist_mm).sum::<f64>() / regs.len() as f64}),
                ));
            }
        }
        if has("tps_warp") {
            let t = template(30.0).context("no template slice at y = 30 mm")?;
            let x = target(30.0).context("no target at y = 30 mm")?;
            let r = register(&t.points, &x, d, &rp.rpm);
            let mean: Vec<[f64; 2]> = t.control.iter().map(|c| c.xz).collect();
            let ib = at(sb, 30.0).unwrap();
            let img = SliceImage {
                classes: sb.classes.index_axis(ndarray::Axis(1), ib),
                grid: stack_grid(sb),
            };
            let out = stack_grid(sa);
            let ig = img.grid;
            write_raw(&o("warp_in.u8"), img.classes.iter().copied(), |c| vec![c]);
            for step in [1usize, 4] {
                let (b, runs, w) = best(n.max(10), || {
                    let m = Tps2::fit(&mean, &r.control, 0.0).unwrap();
                    warp_classes(&img, &out, &m, step)
                });
                let f = format!("warp_out_step{step}.u8");
                write_raw(&o(&f), w.iter().copied(), |c| vec![c]);
                res.push(result(
                    &format!("tps_warp_step{step}"),
                    &format!("P044 y=30mm onto P001 grid {}x{}", out.nx, out.nz),
                    (b, runs),
                    json!({"control_points": mean.len(), "source": mean, "target": r.control,
                           "in_file": "warp_in.u8", "in_shape": [ig.nx, ig.nz],
                           "in_grid": [ig.x0_mm, ig.z0_mm, ig.pixel_mm],
                           "out_shape": [out.nx, out.nz], "out_grid": [out.x0_mm, out.z0_mm, out.pixel_mm],
                           "output": f}),
                ));
            }
        }
    }
    Ok(res)
}

/// The iso-surface kernel alone on the field `surface_from_stack` builds.
fn marching_bench(
    stack: &SliceStack,
    ams: f64,
    p: &SurfaceParams,
    n: usize,
    o: &dyn Fn(&str) -> PathBuf,
) -> Result<Vec<Value>> {
    let k = ams / rhinomorph::align::transform::NORMALISED_AMS_CHOANA_MM;
    let (i_in, i_out) = cut_slices(stack, p)?;
    let full = field::signed_distance(stack, i_in, i_out, k, p.distance_clamp_mm);
    let step = p.field_step;
    let values = full.slice(ndarray::s![..;step, .., ..;step]).to_owned();
    let px = stack.pixel_mm * k * step as f64;
    let s = stack.spacing_mm * k;
    let origin = [
        stack.origin_mm[0] * k,
        stack.y_mm(i_in) * k,
        stack.origin_mm[2] * k,
    ];
    let g = Geometry::from_spacing([px, s, px], origin)?;
    write_f64(&o("average_field.f64"), values.iter().copied());
    // Marching cubes (what surface_from_stack uses) and marching tetrahedra
    // (before it), interleaved run by run so that both see the same load.
    let (mut t_cubes, mut t_tets) = (Vec::new(), Vec::new());
    let (mut cubes, mut tets) = (None, None);
    // One untimed run of each first (the case table is made on first use,
    // and the allocator's pages are warm for every timed run, as they are
    // for the Python peer after its first run).
    let t = Instant::now();
    cubes::iso_surface_padded(&values, &g, 0.0, [0.5, 0.0, 0.5])?;
    let first_cubes_s = t.elapsed().as_secs_f64();
    marching::iso_surface_padded(&values, &g, 0.0, [0.5, 0.0, 0.5])?;
    for _ in 0..n {
        let (_, t, m) = best(1, || {
            cubes::iso_surface_padded(&values, &g, 0.0, [0.5, 0.0, 0.5])
        });
        t_cubes.extend(t);
        cubes = Some(m?);
        let (_, t, m) = best(1, || {
            marching::iso_surface_padded(&values, &g, 0.0, [0.5, 0.0, 0.5])
        });
        t_tets.extend(t);
        tets = Some(m?);
    }
    let (cubes, tets) = (cubes.unwrap(), tets.unwrap());
    let min = |t: &[f64]| t.iter().cloned().fold(f64::INFINITY, f64::min);
    Ok(vec![
        result(
            "marching",
            "average of the 27 NasalSeg cases (signed distance field)",
            (min(&t_cubes), t_cubes),
            json!({"shape": values.shape(), "spacing_mm": [px, s, px], "file": "average_field.f64",
                   "triangles": cubes.faces().len(), "vertices": cubes.vertices().len(),
                   "first_run_s": first_cubes_s,
                   "algorithm": "marching cubes (face-consistent table, asymptotic decider)"}),
        ),
        result(
            "marching_tetrahedra",
            "average of the 27 NasalSeg cases (signed distance field)",
            (min(&t_tets), t_tets),
            json!({"shape": values.shape(), "spacing_mm": [px, s, px],
                   "triangles": tets.faces().len(), "vertices": tets.vertices().len(),
                   "algorithm": "marching tetrahedra (6 tetrahedra per cube)"}),
        ),
    ])
}
