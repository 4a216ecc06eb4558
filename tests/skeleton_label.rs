//! The paper's passage labelling on small hand-drawn right-cavity masks.
//!
//! Drawings: one character per 1 mm pixel, top row = superior. `I`, `M`, `S`
//! are pixels that must come out inferior / middle / superior, `+` mask
//! pixels whose label is not asserted (around junctions), `.` background.
//! The right cavity lies at x < 0 with the septum on the picture's right, so
//! lateral (−x) is to the left of the picture.

use nalgebra::{Matrix2, Vector2};
use ndarray::Array2;
use rhinomorph::skeleton::{
    CavityLabels, LabelWarning, Passage, Side, SkeletonParams, label_passages, label_slice,
};
use rhinomorph::volume::{Geometry2, Image};

/// Right-cavity shape: a superior passage along the septum, a thin (2 px)
/// middle meatus going lateral, and one wall row below it a thick (7 px)
/// inferior meatus.
const RIGHT: &[&str] = &[
    "......................SSSS......",
    "......................SSSS......",
    "......................SSSS......",
    "......................SSSS......",
    "......................SSSS......",
    "......................SSSS......",
    "......................SSSS......",
    "......................SSSS......",
    "......................++++......",
    "...MMMMMMMMMMMMMMMMMM+++++......",
    "...MMMMMMMMMMMMMMMMMM+++++......",
    "......................++++......",
    "..IIIIIIIIIIIIIIIIIII+++++......",
    "..IIIIIIIIIIIIIIIIIII+++++......",
    "..IIIIIIIIIIIIIIIIIIIIIIII......",
    "..IIIIIIIIIIIIIIIIIIIIIIII......",
    "..IIIIIIIIIIIIIIIIIIIIIIII......",
    "..IIIIIIIIIIIIIIIIIIIIIIII......",
    "..IIIIIIIIIIIIIIIIIIIIIIII......",
    "................................",
];

/// Image of a drawing with 1 mm pixels; `x0` is x of column 0, row 0 is at
/// z = rows - 1 (superior) and z decreases downwards.
fn image(rows: &[String], x0: f64) -> (Image<bool>, Array2<char>) {
    let h = rows.len();
    let w = rows[0].len();
    let chars = Array2::from_shape_fn((w, h), |(i, j)| rows[j].as_bytes()[i] as char);
    let geometry = Geometry2 {
        directions: Matrix2::new(1.0, 0.0, 0.0, -1.0),
        origin: Vector2::new(x0, (h - 1) as f64),
    };
    (
        Image {
            data: chars.mapv(|c| c != '.'),
            geometry,
        },
        chars,
    )
}

fn owned(rows: &[&str]) -> Vec<String> {
    rows.iter().map(|s| s.to_string()).collect()
}

fn mirrored(rows: &[&str]) -> Vec<String> {
    rows.iter().map(|s| s.chars().rev().collect()).collect()
}

fn letter(p: Option<Passage>) -> char {
    match p {
        None => '.',
        Some(Passage::Inferior) => 'i',
        Some(Passage::Middle) => 'm',
        Some(Passage::Superior) => 's',
        Some(Passage::Common) => 'c',
    }
}

fn render(labels: &Array2<Option<Passage>>, skeleton: Option<&Array2<bool>>) -> String {
    let (w, h) = labels.dim();
    let mut s = String::new();
    for j in 0..h {
        for i in 0..w {
            let c = letter(labels[[i, j]]);
            s.push(if skeleton.is_some_and(|k| k[[i, j]]) {
                c.to_ascii_uppercase()
            } else {
                c
            });
        }
        s.push('\n');
    }
    s
}

/// Every mask pixel is labelled and every drawn letter gets its passage.
fn assert_matches_drawing(chars: &Array2<char>, labels: &Array2<Option<Passage>>, what: &str) {
    let mut wrong = 0;
    for ((i, j), &c) in chars.indexed_iter() {
        let got = labels[[i, j]];
        assert_eq!(
            got.is_some(),
            c != '.',
            "{what}: pixel ({i},{j}) mask/label mismatch"
        );
        let want = match c {
            'I' => Some(Passage::Inferior),
            'M' => Some(Passage::Middle),
            'S' => Some(Passage::Superior),
            _ => None,
        };
        if want.is_some() && got != want {
            wrong += 1;
        }
    }
    assert_eq!(
        wrong,
        0,
        "{what}: {wrong} pixels mislabelled:\n{}",
        render(labels, None)
    );
}

/// What the paper warns against: each pixel takes the label of the nearest
/// labelled skeleton pixel.
fn nearest_skeleton(
    mask: &Image<bool>,
    skeleton_labels: &[([usize; 2], Passage)],
) -> Array2<Option<Passage>> {
    Array2::from_shape_fn(mask.data.dim(), |(i, j)| {
        if !mask.data[[i, j]] {
            return None;
        }
        skeleton_labels
            .iter()
            .min_by_key(|(p, _)| {
                let (a, b) = (p[0] as i64 - i as i64, p[1] as i64 - j as i64);
                a * a + b * b
            })
            .map(|&(_, l)| l)
    })
}

#[test]
fn thick_and_thin_branches_close_together() {
    let (mask, chars) = image(&owned(RIGHT), -31.5);
    let r = label_passages(&mask, Side::Right, &SkeletonParams::default()).unwrap();
    eprintln!("{}", render(&r.passage, Some(&r.skeleton)));
    assert!(r.warning.is_none());
    let bp = r.main_branch_point.expect("a main branch point");
    // The junction of the middle meatus with the main passage (rows 8-11, cols 20-25).
    assert!(
        (20..=25).contains(&bp[0]) && (8..=11).contains(&bp[1]),
        "{bp:?}"
    );
    assert_matches_drawing(&chars, &r.passage, "growth");

    // Nearest-skeleton labelling gives the top rows of the thick inferior
    // meatus to the thin middle one.
    let skel: Vec<([usize; 2], Passage)> = r
        .skeleton
        .indexed_iter()
        .filter(|(_, v)| **v)
        .map(|((i, j), _)| ([i, j], r.passage[[i, j]].unwrap()))
        .collect();
    let naive = nearest_skeleton(&mask, &skel);
    let stolen = chars
        .indexed_iter()
        .filter(|(p, c)| **c == 'I' && naive[*p] == Some(Passage::Middle))
        .count();
    assert!(
        stolen >= 10,
        "nearest-skeleton mislabels only {stolen} pixels:\n{}",
        render(&naive, None)
    );
}

#[test]
fn left_mirror_image_gets_mirrored_labels() {
    let (right, _) = image(&owned(RIGHT), -31.5);
    let (left, chars) = image(&mirrored(RIGHT), 0.5);
    let p = SkeletonParams::default();
    let r = label_passages(&right, Side::Right, &p).unwrap();
    let l = label_passages(&left, Side::Left, &p).unwrap();
    assert_matches_drawing(&chars, &l.passage, "left");
    let (w, h) = right.data.dim();
    for j in 0..h {
        for i in 0..w {
            assert_eq!(
                r.passage[[i, j]],
                l.passage[[w - 1 - i, j]],
                "pixel ({i},{j})"
            );
        }
    }
    // Both cavities in one slice, split at x = 0.
    let both: Vec<String> = RIGHT
        .iter()
        .zip(mirrored(RIGHT))
        .map(|(a, b)| format!("{a}{b}"))
        .collect();
    let (slice, _) = image(&both, -31.5);
    let s = label_slice(&slice, None, false, &CavityLabels::default(), &p).unwrap();
    assert!(s.warnings.is_empty());
    for j in 0..h {
        for i in 0..w {
            assert_eq!(s.passage[[i, j]], r.passage[[i, j]]);
            assert_eq!(s.passage[[2 * w - 1 - i, j]], r.passage[[i, j]]);
            if right.data[[i, j]] {
                assert_eq!(s.side[[i, j]], Some(Side::Right));
                assert_eq!(s.side[[2 * w - 1 - i, j]], Some(Side::Left));
            }
        }
    }
}

#[test]
fn a_broken_skeleton_gets_every_piece_labelled() {
    // Congestion: the superior passage and the lateral end of the middle
    // meatus are cut off from the rest.
    let mut rows = owned(RIGHT);
    for row in rows.iter_mut().take(3) {
        *row = "......................SSSS......".into();
    }
    rows[3] = "................................".into();
    rows[9] = "...MMMMMMM.MMMMMMMMMM+++++......".into();
    rows[10] = "...MMMMMMM.MMMMMMMMMM+++++......".into();
    let (mask, chars) = image(&rows, -31.5);
    let r = label_passages(&mask, Side::Right, &SkeletonParams::default()).unwrap();
    eprintln!("{}", render(&r.passage, Some(&r.skeleton)));
    assert_eq!(r.graph.components, 3);
    assert_matches_drawing(&chars, &r.passage, "broken");
}

#[test]
fn no_branch_point_falls_back_to_common_with_a_warning() {
    let rows = owned(&[
        "..........",
        "..######..",
        ".########.",
        ".########.",
        "..######..",
        "..........",
    ]);
    let (mask, _) = image(&rows, -10.5);
    let r = label_passages(&mask, Side::Right, &SkeletonParams::default()).unwrap();
    assert_eq!(
        r.warning,
        Some(LabelWarning::NoBranchPoint { side: Side::Right })
    );
    for (m, p) in mask.data.iter().zip(r.passage.iter()) {
        assert_eq!(*p, m.then_some(Passage::Common));
    }
}

#[test]
fn nasopharynx_slices_and_cavity_labels_set_the_side() {
    let both: Vec<String> = RIGHT
        .iter()
        .zip(mirrored(RIGHT))
        .map(|(a, b)| format!("{a}{b}"))
        .collect();
    let (slice, _) = image(&both, -31.5);
    let p = SkeletonParams::default();
    let s = label_slice(&slice, None, true, &CavityLabels::default(), &p).unwrap();
    for ((m, side), pass) in slice.data.iter().zip(s.side.iter()).zip(s.passage.iter()) {
        assert_eq!(*side, m.then_some(Side::Common));
        assert_eq!(*pass, m.then_some(Passage::Common));
    }
    // Cavity labels win over the plane: call everything the left cavity.
    let cavity = Image {
        data: slice.data.mapv(|m| if m { 4 } else { 0 }),
        geometry: slice.geometry,
    };
    let s = label_slice(&slice, Some(&cavity), false, &CavityLabels::default(), &p).unwrap();
    assert!(
        s.side
            .iter()
            .zip(slice.data.iter())
            .all(|(s, m)| *s == m.then_some(Side::Left))
    );
    // A label image on another grid is refused.
    let small = Image {
        data: Array2::from_elem((3, 3), 0),
        geometry: slice.geometry,
    };
    let e = label_slice(&slice, Some(&small), false, &CavityLabels::default(), &p).unwrap_err();
    assert!(e.to_string().contains("cavity label image"), "{e}");
}

#[test]
fn a_bulge_of_one_passage_is_not_a_main_branch_point() {
    // A single slit-like passage with a lateral bulge: thinning leaves a spur
    // into the bulge (longer than the pruning length), so the skeleton has a
    // three-way junction, but the spur ends at the wall: no middle meatus.
    let rows = owned(&[
        "..........",
        "......###.",
        "......###.",
        "......###.",
        "......###.",
        "......###.",
        "..#######.",
        "..#######.",
        "..#######.",
        "..#######.",
        "..#######.",
        "......###.",
        "......###.",
        "......###.",
        "......###.",
        "......###.",
        "..........",
    ]);
    let (mask, _) = image(&rows, -10.5);
    let r = label_passages(&mask, Side::Right, &SkeletonParams::default()).unwrap();
    eprintln!("{}", render(&r.passage, Some(&r.skeleton)));
    let junctions = r
        .graph
        .nodes_of(rhinomorph::skeleton::NodeKind::Branch)
        .filter(|(_, n)| n.curves.len() >= 3)
        .count();
    assert!(junctions >= 1, "the drawing must give a three-way junction");
    assert_eq!(
        r.warning,
        Some(LabelWarning::NoBranchPoint { side: Side::Right })
    );
    // A long thin meatus leaving the same passage is a main branch point.
    let wide: Vec<String> = rows
        .iter()
        .enumerate()
        .map(|(j, r)| {
            if j == 8 {
                "##################".to_string()
            } else {
                format!("........{r}")
            }
        })
        .collect();
    let (mask, _) = image(&wide, -18.5);
    let r = label_passages(&mask, Side::Right, &SkeletonParams::default()).unwrap();
    eprintln!("{}", render(&r.passage, Some(&r.skeleton)));
    assert!(r.warning.is_none() && r.main_branch_point.is_some());
}

/// A congested turbinate cuts the floor of the inferior meatus off within
/// the slice; the floor lies nearer to the end of the middle meatus than to
/// the inferior stub, but it reaches lower than everything attached to the
/// main branch point, so it is inferior (the paper's criterion for the
/// inferior branch), not middle by nearness.
#[test]
fn a_detached_floor_below_everything_is_inferior() {
    let mut rows: Vec<String> = owned(&RIGHT[..11]);
    for _ in 0..3 {
        rows.push("...MM.................IIII......".into());
    }
    for _ in 0..2 {
        rows.push("......................IIII......".into());
    }
    rows.push("................................".into());
    for _ in 0..3 {
        rows.push("..IIIIIIIIIIIIIIII..............".into());
    }
    rows.push("................................".into());
    let (mask, chars) = image(&rows, -31.5);
    let r = label_passages(&mask, Side::Right, &SkeletonParams::default()).unwrap();
    eprintln!("{}", render(&r.passage, Some(&r.skeleton)));
    assert_eq!(r.graph.components, 2);
    assert_matches_drawing(&chars, &r.passage, "detached floor");
}

/// A middle meatus that loops back and rejoins the septal passage higher
/// up: the septal passage above the junction continues the superior
/// branch straight on, so it is superior — not middle, which the junction
/// pixel's first label (passage order) would give.
#[test]
fn the_passage_above_a_rejoining_middle_meatus_is_superior() {
    let mut rows: Vec<String> = Vec::new();
    for _ in 0..6 {
        rows.push(".........................SSSS......".into());
    }
    rows.push(".........................++++......".into());
    for _ in 0..2 {
        rows.push("...MMMMMMMMMMMMMMMMMMMMM+++++......".into());
    }
    for _ in 0..6 {
        rows.push("...MM....................SSSS......".into());
    }
    for _ in 0..2 {
        rows.push("...MMMMMMMMMMMMMMMMMMMMM+++++......".into());
    }
    rows.push(".........................++++......".into());
    for _ in 0..3 {
        rows.push(".........................IIII......".into());
    }
    for _ in 0..6 {
        rows.push("..IIIIIIIIIIIIIIIIIIIIIIIIIII......".into());
    }
    rows.push("...................................".into());
    let (mask, chars) = image(&rows, -34.5);
    let r = label_passages(&mask, Side::Right, &SkeletonParams::default()).unwrap();
    eprintln!("{}", render(&r.passage, Some(&r.skeleton)));
    assert_matches_drawing(&chars, &r.passage, "rejoining middle meatus");
}

/// An inferior meatus that runs around a detached inferior turbinate (a
/// skeleton loop: septal channel down to the floor, the floor lateral, the
/// lateral wall up and back medially to the septal channel) is labelled as
/// one passage, and the short middle meatus above it keeps its label. (The
/// rule that passes over a junction whose lowest branch loops back is
/// exercised on the demo cohort's S015 in tests/csa_phantom.rs; this
/// drawing is labelled right with or without it.)
#[test]
fn an_inferior_meatus_around_a_detached_turbinate_is_one_passage() {
    let mut rows: Vec<String> = Vec::new();
    for _ in 0..12 {
        rows.push(".........................SSSS......".into());
    }
    rows.push(".........................++++......".into());
    for _ in 0..2 {
        rows.push("..............MMMMMMMMMM+++++......".into());
    }
    rows.push(".........................++++......".into());
    for _ in 0..3 {
        rows.push(".........................IIII......".into());
    }
    for _ in 0..3 {
        rows.push("....IIIIIIIIIIIIIIIIIIII+++++......".into());
    }
    for _ in 0..10 {
        rows.push("....III..................IIII......".into());
    }
    for _ in 0..3 {
        rows.push("....IIIIIIIIIIIIIIIIIIIIIIIII......".into());
    }
    rows.push("...................................".into());
    let (mask, chars) = image(&rows, -34.5);
    let r = label_passages(&mask, Side::Right, &SkeletonParams::default()).unwrap();
    eprintln!("{}", render(&r.passage, Some(&r.skeleton)));
    assert_matches_drawing(&chars, &r.passage, "inferior meatus loop");
}
