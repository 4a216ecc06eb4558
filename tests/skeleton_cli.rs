//! `rhinomorph skeleton` on PBM (P1, P4), PNG and 2-D NRRD files.

mod common;

use rhinomorph::io::{ReadLimits, pbm};
use rhinomorph::skeleton::{Method, thin};
use rhinomorph::volume::{AnyImage, Geometry2, Image, Raster};

fn bar() -> Image<bool> {
    // A 3-pixel-thick bar with a 1-pixel stub.
    let rows = [
        "............",
        ".##########.",
        ".##########.",
        ".##########.",
        "......#.....",
        "............",
    ];
    let data = ndarray::Array2::from_shape_fn((12, 6), |(i, j)| rows[j].as_bytes()[i] == b'#');
    Image {
        data,
        geometry: Geometry2::unit(),
    }
}

fn run(args: &[&str]) -> std::process::Output {
    common::bin()
        .arg("skeleton")
        .args(args)
        .output()
        .expect("binary runs")
}

#[test]
fn pbm_plain_and_raw_in_plain_out() {
    let dir = tempfile::tempdir().unwrap();
    let img = bar();
    let p1 = dir.path().join("in.pbm");
    pbm::write(&p1, &img).unwrap();
    // The same picture as P4.
    let (w, h) = img.data.dim();
    let mut p4 = format!("P4\n# comment\n{w} {h}\n").into_bytes();
    for j in 0..h {
        let mut row = vec![0u8; w.div_ceil(8)];
        for i in 0..w {
            if img.data[[i, j]] {
                row[i / 8] |= 0x80 >> (i % 8);
            }
        }
        p4.extend(row);
    }
    let p4_path = dir.path().join("raw.pbm");
    std::fs::write(&p4_path, p4).unwrap();
    for (input, method) in [(&p1, "skimage"), (&p4_path, "zhang-suen")] {
        let out = dir.path().join(format!("out-{method}.pbm"));
        let o = run(&[
            input.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--method",
            method,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(text.starts_with("P1\n12 6\n") && !text.contains('#'));
        let got = pbm::read(&out, &ReadLimits::default()).unwrap();
        let m = if method == "skimage" {
            Method::Skimage
        } else {
            Method::ZhangSuen
        };
        assert_eq!(got.data, thin(img.data.view(), m));
    }
}

#[test]
fn png_and_nrrd_round_trip_in_their_own_format() {
    let dir = tempfile::tempdir().unwrap();
    let img = bar();
    let expected = thin(img.data.view(), Method::Skimage);
    let png_in = dir.path().join("in.png");
    rhinomorph::io::png::write(&png_in, &img).unwrap();
    let png_out = dir.path().join("out.png");
    let o = run(&[png_in.to_str().unwrap(), "--out", png_out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        rhinomorph::io::png::read(&png_out, &ReadLimits::default())
            .unwrap()
            .data,
        expected
    );

    let geometry = Geometry2 {
        directions: nalgebra::Matrix2::new(0.5, 0.0, 0.0, 0.75),
        origin: nalgebra::Vector2::new(-3.0, 10.0),
    };
    let u16img = Image {
        data: img.data.mapv(|b| if b { 7u16 } else { 0 }),
        geometry,
    };
    let nrrd_in = dir.path().join("in.nrrd");
    rhinomorph::io::nrrd::write(
        &nrrd_in,
        &Raster::Image(AnyImage::U16(u16img)),
        &Default::default(),
    )
    .unwrap();
    let nrrd_out = dir.path().join("out.nrrd");
    let o = run(&[
        nrrd_in.to_str().unwrap(),
        "--out",
        nrrd_out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let back = rhinomorph::io::read_raster(&nrrd_out, &ReadLimits::default())
        .unwrap()
        .into_image()
        .unwrap();
    assert_eq!(back.geometry(), &geometry);
    assert_eq!(back.to_mask().data, expected);
}

#[test]
fn bad_inputs_are_errors_that_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.pbm");
    std::fs::write(&bad, "P1\n3 3\n1 0 1\n").unwrap();
    let out = dir.path().join("o.pbm");
    let o = run(&[bad.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.pbm") && err.contains("truncated"),
        "{err}"
    );
    assert!(!out.exists());

    let good = dir.path().join("good.pbm");
    pbm::write(&good, &bar()).unwrap();
    let o = run(&[
        good.to_str().unwrap(),
        "--out",
        dir.path().join("o.png").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("input's format"));
    let o = run(&[
        good.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--method",
        "zhang",
    ]);
    assert!(!o.status.success());
    let o = run(&[
        dir.path().join("x.tif").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("x.tif"));
}
