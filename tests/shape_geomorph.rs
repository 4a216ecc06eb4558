//! The shape engine against the real geomorph 4.0.8 / RRPP 2.1.2
//! (`../shared/reference-data/geomorph-expected`, read its README), on the
//! geomorph example data (`../shared/reference-data/geomorph`, GPL data read
//! at test time, never copied).

mod common;

use nalgebra::DMatrix;
use rhinomorph::shape::anova::anova_type1;
use rhinomorph::shape::data::{self, LandmarkSet, Sliders};
use rhinomorph::shape::gpa::{self, GpaParams, GpaResult};
use rhinomorph::shape::pca::{PcaParams, pca, two_d_array};
use rhinomorph::shape::{Config, formula, sliding};
use serde_json::Value;

fn json(rel: &str) -> Option<Value> {
    let p = common::shared(&format!("reference-data/geomorph-expected/{rel}"))?;
    Some(serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap())
}

fn landmarks(name: &str) -> Option<LandmarkSet> {
    let p = common::shared(&format!("reference-data/geomorph/{name}"))?;
    Some(data::read_landmarks(&p).unwrap())
}

fn sliders(name: &str) -> Sliders {
    let p = common::shared(&format!("reference-data/geomorph/{name}")).unwrap();
    Sliders {
        curves: data::read_curves(&p).unwrap(),
        surfaces: vec![],
        planes: vec![],
    }
}

fn mat(v: &Value) -> Config {
    let rows: Vec<Vec<f64>> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect();
    Config::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

fn vec_f(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn max_diff_m(a: &Config, b: &Config) -> f64 {
    assert_eq!(a.shape(), b.shape());
    (a - b).amax()
}

/// Max abs differences (consensus, centroid size, aligned, tangent distances).
fn compare_gpa(r: &GpaResult, e: &Value, relative_cs: bool) -> [f64; 4] {
    let consensus = max_diff_m(&r.consensus, &mat(&e["consensus"]));
    let cs_e = vec_f(&e["centroid_size"]);
    let cs = if relative_cs {
        r.centroid_size
            .iter()
            .zip(&cs_e)
            .map(|(a, b)| ((a - b) / b).abs())
            .fold(0.0, f64::max)
    } else {
        max_diff(&r.centroid_size, &cs_e)
    };
    let all = e["aligned_tangent_all"].as_array().unwrap();
    assert_eq!(all.len(), r.coords.len());
    let aligned = r
        .coords
        .iter()
        .zip(all)
        .map(|(c, x)| max_diff_m(c, &mat(x)))
        .fold(0.0, f64::max);
    let d: Vec<f64> = r.coords.iter().map(|c| (c - &r.consensus).norm()).collect();
    let dist = max_diff(
        &d,
        &vec_f(&e["procrustes_distance_to_consensus"]["tangent_euclidean"]),
    );
    [consensus, cs, aligned, dist]
}

#[test]
fn plethodon_geomorph_compat_reproduces_gpagen_defaults() {
    let (Some(set), Some(e)) = (
        landmarks("plethodon_landmarks.csv"),
        json("gpa_plethodon.json"),
    ) else {
        return;
    };
    let r = gpa::gpa(&set, &Sliders::default(), &GpaParams::geomorph()).unwrap();
    let e = &e["geomorph_default"];
    let d = compare_gpa(&r, e, false);
    eprintln!(
        "plethodon geomorph_default max abs diff: consensus {:.2e}, Csize {:.2e}, aligned {:.2e}, tangent distance {:.2e}",
        d[0], d[1], d[2], d[3]
    );
    assert!(d.iter().all(|&x| x < 1e-10), "{d:?}");
    assert_eq!(
        r.iterations as u64,
        e["iterations_geomorph_count"].as_u64().unwrap()
    );
    assert!((r.q - e["Q_final"].as_f64().unwrap()).abs() < 1e-12);
    let rot = r.prin_axes_rotation.unwrap();
    assert!(max_diff_m(&rot, &mat(&e["prin_axes_rotation"])) < 1e-10);
}

#[test]
fn plethodon_converged_default_reproduces_tol_1e10() {
    let (Some(set), Some(e)) = (
        landmarks("plethodon_landmarks.csv"),
        json("gpa_plethodon.json"),
    ) else {
        return;
    };
    let r = gpa::gpa(&set, &Sliders::default(), &GpaParams::default()).unwrap();
    let d = compare_gpa(&r, &e["converged"], false);
    eprintln!(
        "plethodon converged max abs diff: consensus {:.2e}, Csize {:.2e}, aligned {:.2e}, tangent distance {:.2e}",
        d[0], d[1], d[2], d[3]
    );
    assert!(d.iter().all(|&x| x < 1e-8), "{d:?}");
    assert!(r.converged);
    // the geomorph default really is different at the 1e-6 level
    let g = gpa::gpa(&set, &Sliders::default(), &GpaParams::geomorph()).unwrap();
    let gap = r
        .coords
        .iter()
        .zip(&g.coords)
        .map(|(a, b)| max_diff_m(a, b))
        .fold(0.0, f64::max);
    assert!(gap > 1e-7 && gap < 1e-5, "{gap}");
}

#[test]
fn plethodon_pca_matches_gm_prcomp() {
    let (Some(set), Some(e)) = (
        landmarks("plethodon_landmarks.csv"),
        json("pca_plethodon.json"),
    ) else {
        return;
    };
    for (section, params) in [
        ("converged", GpaParams::default()),
        ("geomorph_default", GpaParams::geomorph()),
    ] {
        let r = gpa::gpa(&set, &Sliders::default(), &params).unwrap();
        let p = pca(&r.coords, &PcaParams::default()).unwrap();
        let e = &e[section];
        assert_eq!(p.components() as u64, e["n_components"].as_u64().unwrap());
        let ev = max_diff(&p.eigenvalues, &vec_f(&e["eigenvalues"]));
        let pr = max_diff(&p.proportions[..5], &vec_f(&e["proportion_PC1_to_PC5"]));
        let tv = (p.total_variance - e["total_variance"].as_f64().unwrap()).abs();
        let load_e = e["PC1_to_PC5_loadings_sign_normalised"].as_array().unwrap();
        let mut ld: f64 = 0.0;
        for (i, row) in load_e.iter().enumerate() {
            for (j, v) in vec_f(row).iter().enumerate() {
                ld = ld.max((p.loadings[(i, j)] - v).abs());
            }
        }
        let sc = max_diff(
            &p.scores.column(0).iter().copied().collect::<Vec<_>>(),
            &vec_f(&e["scores_PC1_all_specimens_same_sign"]),
        );
        eprintln!(
            "plethodon PCA {section}: max abs diff eigenvalues {ev:.2e}, proportions {pr:.2e}, total variance {tv:.2e}, PC1-5 loadings {ld:.2e}, PC1 scores {sc:.2e}"
        );
        assert!(ev < 1e-10 && pr < 1e-10 && tv < 1e-10, "{ev} {pr} {tv}");
        let tol = if section == "converged" { 1e-6 } else { 1e-8 };
        assert!(ld < tol && sc < tol, "{ld} {sc}");
    }
}

#[test]
fn hummingbirds_bending_energy_sliding_reproduces_geomorph() {
    let (Some(set), Some(e)) = (
        landmarks("hummingbirds_landmarks.csv"),
        json("sliding_hummingbirds_BE.json"),
    ) else {
        return;
    };
    let s = sliders("hummingbirds_curves.csv");
    let r = gpa::gpa(&set, &s, &GpaParams::geomorph()).unwrap();
    let e = &e["result"];
    let d = compare_gpa(&r, e, true);
    eprintln!(
        "hummingbirds BE geomorph max abs diff: consensus {:.2e}, Csize (relative) {:.2e}, aligned {:.2e}, tangent distance {:.2e}",
        d[0], d[1], d[2], d[3]
    );
    assert!(d.iter().all(|&x| x < 1e-8), "{d:?}");
    assert_eq!(
        r.iterations as u64,
        e["iterations_geomorph_count"].as_u64().unwrap()
    );
    assert_eq!(
        r.sliding_passes as u64,
        e["sliding_passes"].as_u64().unwrap()
    );
    assert!((r.q - e["Q_final"].as_f64().unwrap()).abs() < 1e-8);
    assert!(!r.converged);
}

/// Total bending energy of the specimens relative to the consensus, both at
/// unit size, with the consensus's bending-energy matrix.
fn total_bending_energy(r: &GpaResult) -> f64 {
    let unit = |c: &Config| {
        let (u, _) = gpa::centre_scale(c, "x").unwrap();
        u
    };
    let m = unit(&r.consensus);
    let l = sliding::bending_energy_matrix(&m).unwrap();
    r.coords
        .iter()
        .map(|c| {
            let u = unit(c);
            let rot = gpa::rotation_onto(&m, &u);
            sliding::bending_energy(&(u * rot), &m, &l)
        })
        .sum()
}

#[test]
fn converged_sliding_reduces_bending_energy_versus_no_sliding() {
    let Some(set) = landmarks("hummingbirds_landmarks.csv") else {
        return;
    };
    let s = sliders("hummingbirds_curves.csv");
    let params = GpaParams {
        proj: false,
        ..GpaParams::default()
    };
    let fixed = gpa::gpa(&set, &Sliders::default(), &params).unwrap();
    let slid = gpa::gpa(&set, &s, &params).unwrap();
    let (be0, be1) = (total_bending_energy(&fixed), total_bending_energy(&slid));
    eprintln!(
        "hummingbirds total bending energy: no sliding {be0:.6}, converged BE sliding {be1:.6} ({} passes, converged {})",
        slid.sliding_passes, slid.converged
    );
    assert!(be1 < 0.9 * be0, "{be1} vs {be0}");
    assert!(slid.converged && slid.sliding_passes >= 1);
    // geomorph's accumulated slides reduce it too
    let geo = gpa::gpa(
        &set,
        &s,
        &GpaParams {
            proj: false,
            ..GpaParams::geomorph()
        },
    )
    .unwrap();
    let be2 = total_bending_energy(&geo);
    eprintln!("hummingbirds total bending energy, geomorph compat sliding: {be2:.6}");
    assert!(be2 < be0);
}

#[test]
fn plethodon_type1_anova_matches_procd_lm() {
    let (Some(set), Some(e)) = (
        landmarks("plethodon_landmarks.csv"),
        json("procD_plethodon_species_x_site.json"),
    ) else {
        return;
    };
    let g = data::read_groups(
        &common::shared("reference-data/geomorph/plethodon_specimens.csv").unwrap(),
    )
    .unwrap();
    let r = gpa::gpa(&set, &Sliders::default(), &GpaParams::geomorph()).unwrap();
    let f = formula::parse("coords ~ species * site").unwrap();
    let y = two_d_array(&r.coords);
    let t = anova_type1(&y, &f, &g, &set.specimens, &set.names, 999, 1).unwrap();
    let mut worst: f64 = 0.0;
    for (row, exp) in t.iter().zip(e["table"].as_array().unwrap()) {
        assert_eq!(row.term, exp["term"].as_str().unwrap());
        assert_eq!(row.df as u64, exp["Df"].as_u64().unwrap());
        for (got, key) in [
            (row.ss, "SS"),
            (row.ms.unwrap(), "MS"),
            (row.rsq.unwrap(), "Rsq"),
        ] {
            worst = worst.max((got - exp[key].as_f64().unwrap()).abs());
        }
        let fe = exp["F"].as_f64().unwrap();
        worst = worst.max((row.f.unwrap() - fe).abs() / fe);
    }
    let res = &t[3];
    assert_eq!(res.df, 36);
    worst = worst.max((res.ss - e["residuals"]["SS"].as_f64().unwrap()).abs());
    worst = worst.max((t[4].ss - e["total"]["SS"].as_f64().unwrap()).abs());
    eprintln!("plethodon type I ANOVA: max abs diff SS/MS/Rsq (and relative F) {worst:.2e}");
    assert!(worst < 1e-10, "{worst}");
    // RRPP: P ≤ 0.005 and Z within 1.5 of geomorph's (another generator).
    for (row, exp) in t.iter().zip(e["table"].as_array().unwrap()) {
        let (z, p) = (row.z.unwrap(), row.p.unwrap());
        let ze = exp["Z"].as_f64().unwrap();
        eprintln!(
            "plethodon RRPP {}: Z {z:.3} (geomorph {ze:.3}), P {p:.4} (geomorph {})",
            row.term, exp["P"]
        );
        assert!(p <= 0.005, "{} P = {p}", row.term);
        assert!((z - ze).abs() < 1.5, "{} Z = {z} vs {ze}", row.term);
    }
    // Same seed, same P and Z; another seed, another stream.
    let again = anova_type1(&y, &f, &g, &set.specimens, &set.names, 999, 1).unwrap();
    assert_eq!(
        t.iter().map(|r| (r.z, r.p)).collect::<Vec<_>>(),
        again.iter().map(|r| (r.z, r.p)).collect::<Vec<_>>()
    );
    let other = anova_type1(&y, &f, &g, &set.specimens, &set.names, 999, 2).unwrap();
    assert_ne!(t[0].z, other[0].z);
}

/// Our permutation distribution of F (another generator than R's) has a
/// Box–Cox λ and a mean close to geomorph's (λ −0.066, −0.059, 0; mean F
/// 0.98–1.03 for the three terms).
#[test]
fn plethodon_rrpp_boxcox_lambda_is_near_geomorphs() {
    let (Some(set), Some(e)) = (
        landmarks("plethodon_landmarks.csv"),
        json("procD_plethodon_species_x_site.json"),
    ) else {
        return;
    };
    let g = data::read_groups(
        &common::shared("reference-data/geomorph/plethodon_specimens.csv").unwrap(),
    )
    .unwrap();
    let r = gpa::gpa(&set, &Sliders::default(), &GpaParams::geomorph()).unwrap();
    let f = formula::parse("coords ~ species * site").unwrap();
    let y = two_d_array(&r.coords);
    let d = rhinomorph::shape::anova::design(&f, &g, &set.specimens, &set.names).unwrap();
    let perms = rhinomorph::shape::rrpp::permutations(y.nrows(), 999, 1);
    let fs = rhinomorph::shape::rrpp::permuted_f(&y, &d, &perms);
    for (j, term) in d.labels.iter().enumerate() {
        let col: Vec<f64> = fs.iter().map(|r| r[j]).collect();
        let l = rhinomorph::shape::rrpp::boxcox_lambda(&col[1..]);
        let le = e["Z_variants"][term]["boxcox_lambda"].as_f64().unwrap();
        let mean = col[1..].iter().sum::<f64>() / 999.0;
        let me = e["random_F_summary"][term]["mean"].as_f64().unwrap();
        eprintln!(
            "{term}: Box–Cox λ {l:.4} (geomorph {le:.4}); mean random F {mean:.3} (geomorph {me:.3})"
        );
        assert!((l - le).abs() < 0.2, "{term}: λ {l} vs {le}");
        assert!(
            (mean - me).abs() < 0.15,
            "{term}: mean random F {mean} vs {me}"
        );
    }
}

/// A plain GPA written here from SVDs (Gower 1975): centre, unit size, rotate
/// every configuration onto specimen 1, then repeatedly onto the unit mean
/// (proper rotations only) until the mean stops moving; then principal axes.
fn direct_gpa(configs: &[Config]) -> (Vec<Config>, Config) {
    let k = configs[0].ncols();
    let unit: Vec<Config> = configs
        .iter()
        .map(|c| {
            let m = c.row_mean();
            let mut x = c.clone();
            for mut r in x.row_iter_mut() {
                r -= &m;
            }
            let n = x.norm();
            x / n
        })
        .collect();
    let rot = |target: &Config, y: &Config| -> DMatrix<f64> {
        // maximise tr(Rᵀ yᵀ target) over proper rotations
        let svd = (y.transpose() * target).svd(true, true);
        let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
        let mut d = DMatrix::identity(k, k);
        if (&u * &vt).determinant() < 0.0 {
            d[(k - 1, k - 1)] = -1.0;
        }
        u * d * vt
    };
    let mut ys: Vec<Config> = unit.iter().map(|y| y * rot(&unit[0], y)).collect();
    let mut mean = Config::zeros(configs[0].nrows(), k);
    for _ in 0..10_000 {
        let mut m = ys.iter().fold(Config::zeros(mean.nrows(), k), |a, b| a + b);
        m /= m.norm();
        ys = ys.iter().map(|y| y * rot(&m, y)).collect();
        let done = (&m - &mean).amax() < 1e-14;
        mean = m;
        if done {
            break;
        }
    }
    // principal axes of the mean, each axis sign-fixed so that V[i,i] > 0
    let svd = mean.clone().svd(false, true);
    let mut v = svd.v_t.unwrap().transpose();
    for i in 0..k {
        if v[(i, i)] <= 0.0 {
            let c = -v.column(i);
            v.set_column(i, &c);
        }
    }
    let ys: Vec<Config> = ys.iter().map(|y| y * &v).collect();
    let mut m = ys.iter().fold(Config::zeros(mean.nrows(), k), |a, b| a + b);
    m /= m.norm();
    (ys, m)
}

#[test]
fn scallops_fixed_landmarks_in_3d_agree_with_a_direct_svd_gpa() {
    let Some(all) = landmarks("scallops_landmarks.csv") else {
        return;
    };
    assert_eq!(all.k(), 3);
    let set = all.select(&[0, 1, 2, 3, 4]).unwrap();
    let params = GpaParams {
        proj: false,
        ..GpaParams::default()
    };
    let r = gpa::gpa(&set, &Sliders::default(), &params).unwrap();
    let (ys, m) = direct_gpa(&set.configs);
    let dm = max_diff_m(&r.consensus, &m);
    let dc = r
        .coords
        .iter()
        .zip(&ys)
        .map(|(a, b)| max_diff_m(a, b))
        .fold(0.0, f64::max);
    for (c, raw) in r.centroid_size.iter().zip(&set.configs) {
        assert!((c - gpa::centroid_size(raw)).abs() < 1e-12);
    }
    eprintln!(
        "scallops landmarks 1-5 (3-D) vs direct SVD GPA: consensus {dm:.2e}, aligned {dc:.2e}"
    );
    assert!(dm < 1e-8 && dc < 1e-8, "{dm} {dc}");
    for c in &r.coords {
        let rot = gpa::rotation_onto(c, &set.configs[0]);
        assert!((rot.determinant() - 1.0).abs() < 1e-10);
    }
}
