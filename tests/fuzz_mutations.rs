//! Mutation fuzzing of every reader, sized for CI (issue 14).
//!
//! For each input format a few small valid seed files are mutated with a
//! seeded generator (bit flips, byte edits, insertions, deletions, duplicated
//! chunks, truncation, tokens of the format's grammar, edits of numeric header
//! fields — including huge claimed sizes —, and for gzip formats the same edits
//! applied *inside* the compressed stream, recompressed), and every case is
//! read. Each case must:
//! - not panic (`catch_unwind`), not hang (a watchdog aborts after 20 s);
//! - stay within a heap budget (a counting global allocator tracks the
//!   reader's peak; half the cases use the default [`ReadLimits`], whose
//!   2³⁰-sample claim over a few bytes of data must not be allocated up front);
//! - when it fails, return an error whose message names the file.
//!
//! Cases per format: `RHINOMORPH_FUZZ_MUTATIONS` (default 10 000). Case `k` of
//! format `F` is fully determined by `(F, k)`; replay one with
//! `RHINOMORPH_FUZZ_CASE=k`. Cases are written to a scratch folder (see
//! [`scratch_root`]; an abort leaves the last input there, a pass removes it), and a
//! failing one is copied to `target/tmp/fuzz-mutations/crashes/`; a crash that
//! is fixed gets its input kept in `tests/regressions/` (replayed by
//! `tests/robustness.rs`).
//!
//! The gzip-bomb tests below check the allocation rule on purpose-built files:
//! a header claiming 10¹² samples is refused before allocating, a claim within
//! the limit over a short stream allocates with the data actually decompressed,
//! and a stream that decompresses to far more than the claim is cut off at it.

mod common;

use flate2::Compression;
use flate2::write::GzEncoder;
use rhinomorph::io::ReadLimits;
use rhinomorph::io::mesh::{MeshReadOptions, gltf, ply, read_mesh, stl};
use rhinomorph::mesh::Units;
use rhinomorph::volume::{AnyVolume, Geometry, Geometry2, Image, Raster, Volume};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

// ------------------------------------------------------------ heap tracking

/// Heap budget of one read (bytes). Seeds are < 2 kB; the largest legitimate
/// buffer is a claim of 2²⁰ samples × 8 bytes with the small limits, or the
/// data actually present with the default limits.
const BUDGET: usize = 48 << 20;
/// Requests above this are refused (the process would abort): the case fails.
const HARD: usize = 1 << 30;

#[path = "common/heap.rs"]
mod heap;
use heap::tracked;

#[global_allocator]
static ALLOC: heap::Counting<HARD> = heap::Counting;

// ------------------------------------------------------------ generator

/// SplitMix64: tiny, seeded, identical on every platform.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Self(seed ^ 0x9E37_79B9_7F4A_7C15)
    }
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
    fn chance(&mut self, num: u64, den: u64) -> bool {
        self.next() % den < num
    }
    fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    })
}

// ------------------------------------------------------------ formats

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fmt {
    NrrdRaw,
    NrrdGzip,
    NrrdAscii,
    Nii,
    NiiGz,
    Pbm,
    LandmarkCsv,
    MrkJson,
    Fcsv,
    StlAscii,
    StlBinary,
    Obj,
    PlyAscii,
    PlyBinary,
    Gltf,
    Glb,
    Study,
}

impl Fmt {
    fn file_name(self) -> &'static str {
        match self {
            Fmt::NrrdRaw | Fmt::NrrdGzip | Fmt::NrrdAscii => "case.nrrd",
            Fmt::Nii => "case.nii",
            Fmt::NiiGz => "case.nii.gz",
            Fmt::Pbm => "case.pbm",
            Fmt::LandmarkCsv => "case.csv",
            Fmt::MrkJson => "case.mrk.json",
            Fmt::Fcsv => "case.fcsv",
            Fmt::StlAscii | Fmt::StlBinary => "case.stl",
            Fmt::Obj => "case.obj",
            Fmt::PlyAscii | Fmt::PlyBinary => "case.ply",
            Fmt::Gltf => "case.gltf",
            Fmt::Glb => "case.glb",
            Fmt::Study => "case.toml",
        }
    }
    fn is_text(self) -> bool {
        !matches!(
            self,
            Fmt::NrrdGzip | Fmt::Nii | Fmt::NiiGz | Fmt::StlBinary | Fmt::PlyBinary | Fmt::Glb
        )
    }
}

fn small_limits() -> ReadLimits {
    ReadLimits {
        max_voxels: 1 << 20,
        max_header_bytes: 1 << 16,
    }
}

/// Reads `path` with the reader of `fmt`: `Ok` or the error's message.
fn read(fmt: Fmt, path: &Path, limits: &ReadLimits, units: Option<Units>) -> Result<(), String> {
    match fmt {
        Fmt::NrrdRaw | Fmt::NrrdGzip | Fmt::NrrdAscii => rhinomorph::io::nrrd::read(path, limits)
            .map(drop)
            .map_err(|e| e.to_string()),
        Fmt::Nii | Fmt::NiiGz => rhinomorph::io::nifti::read(path, limits)
            .map(drop)
            .map_err(|e| e.to_string()),
        Fmt::Pbm => rhinomorph::io::pbm::read(path, limits)
            .map(drop)
            .map_err(|e| e.to_string()),
        Fmt::LandmarkCsv | Fmt::MrkJson | Fmt::Fcsv => {
            rhinomorph::io::landmarks::read_landmarks(path)
                .map(drop)
                .map_err(|e| e.to_string())
        }
        Fmt::Study => rhinomorph::study::Study::from_file(path)
            .map(drop)
            .map_err(|e| e.to_string()),
        _ => read_mesh(
            path,
            &MeshReadOptions {
                units,
                limits: *limits,
            },
        )
        .map(drop)
        .map_err(|e| e.to_string()),
    }
}

fn float_volume() -> AnyVolume {
    let g = Geometry::from_spacing([1.0, 1.0, 2.0], [0.0, 0.0, 0.0]).unwrap();
    let samples: Vec<f32> = (0..3 * 2 * 2).map(|i| i as f32 * 0.25 - 1.0).collect();
    AnyVolume::F32(Volume::from_file_order([3, 2, 2], samples, g).unwrap())
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = GzEncoder::new(Vec::new(), Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn gunzip(bytes: &[u8]) -> Option<Vec<u8>> {
    use std::io::Read;
    let mut out = Vec::new();
    flate2::read::MultiGzDecoder::new(bytes)
        .read_to_end(&mut out)
        .ok()?;
    Some(out)
}

/// Valid seed files of one format (all must read successfully).
fn seeds(fmt: Fmt, dir: &Path) -> Vec<Vec<u8>> {
    use rhinomorph::io::landmarks::{Landmark, LandmarkSet, encode_csv, encode_markups_json};
    use rhinomorph::io::nrrd::{WriteOptions, encode};
    let (v, f) = common::cuboid(10.0, 20.0, 30.0, [0.0; 3]);
    let set = || LandmarkSet {
        subject: Some("P1".into()),
        landmarks: vec![
            Landmark {
                name: "AMS".into(),
                position: rhinomorph::frame::LpsPoint::new(1.5, -2.0, 3.25),
            },
            Landmark {
                name: "choana".into(),
                position: rhinomorph::frame::LpsPoint::new(1.0, 55.0, 4.0),
            },
        ],
        undefined: vec!["PNS".into()],
    };
    let raw = WriteOptions {
        raw: true,
        ..Default::default()
    };
    match fmt {
        Fmt::NrrdRaw => vec![
            encode(&Raster::Volume(common::small_volume()), &raw).unwrap(),
            encode(&Raster::Volume(float_volume()), &raw).unwrap(),
        ],
        Fmt::NrrdGzip => vec![
            encode(&Raster::Volume(common::small_volume()), &Default::default()).unwrap(),
            encode(&Raster::Volume(float_volume()), &Default::default()).unwrap(),
        ],
        Fmt::NrrdAscii => vec![
            b"NRRD0004\ntype: short\ndimension: 3\nspace: right-anterior-superior\n\
              sizes: 2 2 2\nspace directions: (1,0,0) (0,1.5,0) (0,0,2)\n\
              kinds: domain domain domain\nspace origin: (1,2,3)\nencoding: ascii\n\n\
              1 2 3 4\n5 6 7 8\n"
                .to_vec(),
            b"NRRD0005\ntype: float\ndimension: 2\nsizes: 3 2\nspacings: 0.5 0.25\n\
              encoding: text\nendian: little\n\n0.5 -1 2.25\n3 4 1e-3\n"
                .to_vec(),
        ],
        Fmt::Nii | Fmt::NiiGz => {
            let p = dir.join(fmt.file_name());
            let mut out = Vec::new();
            for vol in [common::small_volume(), float_volume()] {
                rhinomorph::io::nifti::write(&p, &vol).unwrap();
                let b = std::fs::read(&p).unwrap();
                // The writer picks gzip from the name; keep each variant as named.
                let is_gz = b.starts_with(&[0x1f, 0x8b]);
                out.push(match (fmt, is_gz) {
                    (Fmt::Nii, true) => gunzip(&b).unwrap(),
                    (Fmt::NiiGz, false) => gzip(&b),
                    _ => b,
                });
            }
            out
        }
        Fmt::Pbm => {
            let img = Image::from_file_order(
                [5, 3],
                (0..15).map(|i| i % 3 == 0).collect(),
                Geometry2::unit(),
            )
            .unwrap();
            let plain = rhinomorph::io::pbm::encode(&img);
            // Raw P4 of the same picture: rows padded to whole bytes.
            let mut p4 = b"P4\n# raw\n5 3\n".to_vec();
            for y in 0..3 {
                let mut byte = 0u8;
                for x in 0..5 {
                    if (y * 5 + x) % 3 == 0 {
                        byte |= 0x80 >> x;
                    }
                }
                p4.push(byte);
            }
            vec![plain, p4]
        }
        Fmt::LandmarkCsv => vec![encode_csv(&[set()])],
        Fmt::MrkJson => vec![
            encode_markups_json(&set()).into_bytes(),
            encode_markups_json(&set())
                .replace("\"LPS\"", "\"RAS\"")
                .into_bytes(),
        ],
        Fmt::Fcsv => vec![
            b"# Markups fiducial file version = 4.11\n# CoordinateSystem = LPS\n\
              # columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n\
              vtkMRMLMarkupsFiducialNode_0,10.5,-20.25,30,0,0,0,1,1,1,0,AMS,,\n\
              vtkMRMLMarkupsFiducialNode_1,11,40,31,0,0,0,1,1,1,0,choana,,\n"
                .to_vec(),
        ],
        Fmt::StlAscii => vec![stl::encode_ascii("box", &v, &f).into_bytes()],
        Fmt::StlBinary => vec![stl::encode_binary(&v, &f)],
        Fmt::Obj => {
            let mut s = String::from("o box\nv 0 0 0\nv 10 0 0\nv 10 20 0\nv 0 20 0\n");
            s += "v 0 0 30\nv 10 0 30\nv 10 20 30\nv 0 20 30\nvn 0 0 1\nvt 0.5 0.5\n";
            s += "g a\nf 1/1/1 4/1/1 3/1/1 2/1/1\nf 1 2 6 5\nf 1 5 8 4\ng b\nf -4 -3 -2 -1\n\
                  f 3 4 8 7\nf 2 3 7 6\nl 1 2\n";
            vec![s.into_bytes()]
        }
        Fmt::PlyAscii => vec![ply::encode(&v, &f, false)],
        Fmt::PlyBinary => vec![ply::encode(&v, &f, true)],
        Fmt::Gltf => vec![gltf::encode(&v, &f, false, None).0],
        Fmt::Glb => vec![gltf::encode(&v, &f, true, None).0],
        Fmt::Study => {
            std::fs::create_dir_all(dir.join("data")).unwrap();
            std::fs::write(dir.join("data/P001_seg.nrrd"), b"x").unwrap();
            std::fs::write(dir.join("data/P001.fcsv"), b"x").unwrap();
            std::fs::write(dir.join("groups.csv"), b"subject,group\nP001,a\nP2,b\n").unwrap();
            vec![
                b"name = \"s\"\nseed = 7\ngroups = \"groups.csv\"\n[input]\nkind = \"labels\"\n\
                  labels = [3, 4, 5]\n[[subjects]]\nfile = \"data/P001_seg.nrrd\"\n\
                  landmarks = \"data/P001.fcsv\"\ncovariates = { sex = \"F\", age = 40 }\n\
                  [[subjects]]\nid = \"P2\"\nfiles = [\"data/P001_seg.nrrd\"]\n\
                  [prep]\nopening_radius_mm = 9.5\n[register]\nlambdas = [0.1, 1]\n\
                  [shape]\ncompat = \"geomorph\"\nformula = \"shape ~ group\"\n"
                    .to_vec(),
            ]
        }
    }
}

// ------------------------------------------------------------ mutations

/// Tokens of the formats' grammars and awkward values.
const TOKENS: &[&str] = &[
    "\n",
    "\r\n",
    " ",
    "\t",
    "\0",
    "{",
    "}",
    "[",
    "]",
    "(",
    ")",
    "\"",
    ",",
    "=",
    ":",
    ":=",
    "#",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "solid ",
    "endsolid\n",
    "facet normal 0 0 0\n",
    "outer loop\n",
    "vertex 1 2 3\n",
    "element vertex 1000000000000\n",
    "element face 4294967296\n",
    "property float x\n",
    "property list uint int vertex_indices\n",
    "format binary_big_endian 1.0\n",
    "end_header\n",
    "f 0 0 0\n",
    "f -9 1 2\n",
    "f 1 2 3 4 5 6 7 8 9\n",
    "v 1 2 3\n",
    "v nan 0 0\n",
    "sizes: 10000 10000 10000\n",
    "sizes: 1024 1024 1024\n",
    "encoding: gzip\n",
    "encoding: raw\n",
    "type: double\n",
    "dimension: 9\n",
    "byte skip: -1\n",
    "line skip: 1000000\n",
    "data file: LIST\n",
    "data file: ../missing.raw\n",
    "space: left-posterior-superior\n",
    "space directions: none (0,0,0) (nan,0,0)\n",
    "space origin: (inf,0,0)\n",
    "\"byteStride\":1,",
    "\"count\":4294967295,",
    "\"byteLength\":1000000000000,",
    "\"byteOffset\":4294967290,",
    "\"uri\":\"../x.bin\",",
    "\"uri\":\"data:application/octet-stream;base64,AAAA\",",
    "\"coordinateSystem\":\"RAS\",",
    "\"position\":[null,1,2],",
    "\u{feff}",
    "\u{1F600}",
    "[[subjects]]\n",
    "labels = [1,2]\n",
    "kind = \"ct\"\n",
    "seed = -1\n",
    "P4\n",
    "P1\n",
];

/// Replacements for a number already in the file (header field edits).
const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "1",
    "2",
    "7",
    "255",
    "32767",
    "65536",
    "1048577",
    "2147483648",
    "4294967295",
    "4294967296",
    "1000000000000",
    "18446744073709551616",
    "99999999999999999999999",
    "1e400",
    "-0",
    "0.5",
    "nan",
    "inf",
];

const I16S: &[i16] = &[
    0, 1, -1, 2, 3, 4, 7, 8, 16, 32, 64, 255, 1000, 10000, 32767, -32768,
];
const U32S: &[u32] = &[
    0,
    1,
    3,
    12,
    84,
    0x7fff_ffff,
    0x8000_0000,
    u32::MAX,
    65536,
    1 << 20,
    1 << 30,
];
const F32S: &[f32] = &[
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    348.0,
    352.0,
    1e30,
    -1e30,
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::MIN_POSITIVE,
    1e-40,
];

/// Byte offsets of binary header fields worth editing: (offset, kind).
#[derive(Clone, Copy)]
enum Field {
    I16,
    U32,
    F32,
}

fn binary_fields(fmt: Fmt, len: usize) -> Vec<(usize, Field)> {
    let mut out = Vec::new();
    match fmt {
        Fmt::Nii | Fmt::NiiGz => {
            out.push((0, Field::U32)); // sizeof_hdr
            for k in 0..8 {
                out.push((40 + 2 * k, Field::I16)); // dim[k]
            }
            out.push((70, Field::I16)); // datatype
            out.push((72, Field::I16)); // bitpix
            for k in 0..8 {
                out.push((76 + 4 * k, Field::F32)); // pixdim[k]
            }
            out.push((108, Field::F32)); // vox_offset
            out.push((112, Field::F32)); // scl_slope
            out.push((116, Field::F32)); // scl_inter
            out.push((252, Field::I16)); // qform_code
            out.push((254, Field::I16)); // sform_code
            for k in 0..18 {
                out.push((256 + 4 * k, Field::F32)); // quatern_*, qoffset_*, srow_*
            }
        }
        Fmt::StlBinary => {
            out.push((80, Field::U32)); // triangle count
            for k in 0..12 {
                out.push((84 + 4 * k, Field::F32)); // first facet's normal and corners
            }
        }
        Fmt::Glb => {
            out.push((8, Field::U32)); // total length
            out.push((12, Field::U32)); // JSON chunk length
            out.push((16, Field::U32)); // JSON chunk type
        }
        Fmt::PlyBinary => {}
        _ => {}
    }
    if len > 8 {
        // Anywhere, for the formats whose data are binary numbers.
        if matches!(
            fmt,
            Fmt::PlyBinary | Fmt::StlBinary | Fmt::Glb | Fmt::NrrdRaw
        ) {
            out.push((len / 2, Field::F32));
        }
    }
    out.retain(|&(o, k)| {
        o + match k {
            Field::I16 => 2,
            _ => 4,
        } <= len
    });
    out
}

/// Replaces one run of ASCII digits (a number of a header or body) with a
/// value from [`NUMBERS`].
fn edit_number(b: &mut Vec<u8>, rng: &mut Rng) -> bool {
    let runs: Vec<(usize, usize)> = {
        let mut runs = Vec::new();
        let mut i = 0;
        while i < b.len() {
            if b[i].is_ascii_digit() {
                let s = i;
                while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                    i += 1;
                }
                runs.push((s, i));
            } else {
                i += 1;
            }
        }
        runs
    };
    if runs.is_empty() {
        return false;
    }
    let (s, e) = *rng.pick(&runs);
    let n = rng.pick(NUMBERS).as_bytes();
    b.splice(s..e, n.iter().copied());
    true
}

fn mutate_once(fmt: Fmt, b: &mut Vec<u8>, rng: &mut Rng) {
    let n = b.len();
    let at = |rng: &mut Rng| rng.below(n.max(1));
    match rng.below(11) {
        0 if n > 0 => {
            let i = at(rng);
            b[i] ^= 1 << rng.below(8);
        }
        1 if n > 0 => {
            let i = at(rng);
            b[i] = *rng.pick(&[0u8, 0xff, b'\n', b' ', b'0', b'9', b'-', 0x80, 0x7f]);
        }
        2 => {
            let i = rng.below(n + 1);
            let k = 1 + rng.below(16);
            let bytes: Vec<u8> = (0..k).map(|_| rng.next() as u8).collect();
            b.splice(i..i, bytes);
        }
        3 if n > 0 => {
            let i = at(rng);
            let k = 1 + rng.below(64);
            b.drain(i..(i + k).min(n));
        }
        4 if n > 0 => {
            let i = at(rng);
            let k = 1 + rng.below(256);
            let chunk = b[i..(i + k).min(n)].to_vec();
            let j = rng.below(n + 1);
            b.splice(j..j, chunk);
        }
        5 => b.truncate(rng.below(n + 1)),
        6 | 7 if fmt.is_text() || rng.chance(1, 2) => {
            let tok = rng.pick(TOKENS).as_bytes();
            let i = rng.below(n + 1);
            let end = if rng.chance(1, 2) {
                // Replace the word at i.
                let mut e = i;
                while e < n && !b" \t\n,:=()[]{}\"".contains(&b[e]) {
                    e += 1;
                }
                e
            } else {
                i
            };
            b.splice(i..end, tok.iter().copied());
        }
        8 | 9 => {
            let fields = binary_fields(fmt, n);
            if !fields.is_empty() && rng.chance(2, 3) {
                let (o, k) = *rng.pick(&fields);
                match k {
                    Field::I16 => b[o..o + 2].copy_from_slice(&rng.pick(I16S).to_le_bytes()),
                    Field::U32 => b[o..o + 4].copy_from_slice(&rng.pick(U32S).to_le_bytes()),
                    Field::F32 => b[o..o + 4].copy_from_slice(&rng.pick(F32S).to_le_bytes()),
                }
            } else if !edit_number(b, rng) && n >= 4 {
                let o = rng.below(n - 3);
                b[o..o + 4].copy_from_slice(&rng.pick(U32S).to_le_bytes());
            }
        }
        _ => {
            // Swap two lines (text) or two 4-byte words (binary).
            if n >= 8 {
                let i = rng.below(n - 3);
                let j = rng.below(n - 3);
                for k in 0..4 {
                    b.swap(i + k, j + k);
                }
            }
        }
    }
}

/// One mutated case of `fmt` from `seed`.
fn mutate(fmt: Fmt, seed: &[u8], rng: &mut Rng) -> Vec<u8> {
    let rounds = 1 + rng.below(4);
    let inside = rng.chance(1, 2);
    match fmt {
        // Mutate the decompressed file and compress again (otherwise the CRC
        // stops nearly every case at the gzip layer).
        Fmt::NiiGz if inside => {
            let mut plain = gunzip(seed).unwrap();
            for _ in 0..rounds {
                mutate_once(Fmt::Nii, &mut plain, rng);
            }
            gzip(&plain)
        }
        // Header and decompressed data mutated as one text, then re-split at
        // the blank line and the data compressed again.
        Fmt::NrrdGzip if inside => {
            let cut = seed.windows(2).position(|w| w == b"\n\n").unwrap() + 2;
            let mut plain = seed[..cut].to_vec();
            plain.extend(gunzip(&seed[cut..]).unwrap());
            for _ in 0..rounds {
                mutate_once(Fmt::NrrdRaw, &mut plain, rng);
            }
            match plain.windows(2).position(|w| w == b"\n\n") {
                Some(c) => {
                    let mut out = plain[..c + 2].to_vec();
                    out.extend(gzip(&plain[c + 2..]));
                    out
                }
                None => plain,
            }
        }
        _ => {
            let mut b = seed.to_vec();
            for _ in 0..rounds {
                mutate_once(fmt, &mut b, rng);
            }
            b
        }
    }
}

// ------------------------------------------------------------ driver

fn cases() -> u64 {
    std::env::var("RHINOMORPH_FUZZ_MUTATIONS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000)
}

/// Where cases are written: `RHINOMORPH_FUZZ_DIR`, else `/dev/shm` when it
/// exists (a disk shared with builders makes each rewrite cost milliseconds),
/// else `target/tmp`.
fn scratch_root() -> PathBuf {
    if let Some(d) = std::env::var_os("RHINOMORPH_FUZZ_DIR") {
        return PathBuf::from(d);
    }
    let shm = Path::new("/dev/shm");
    if shm.is_dir() {
        return shm.join(format!("rhinomorph-fuzz-{}", std::process::id()));
    }
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz-mutations")
}

fn work_dir(fmt: Fmt) -> PathBuf {
    let d = scratch_root().join(format!("{fmt:?}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn panic_text(e: Box<dyn std::any::Any + Send>) -> String {
    e.downcast_ref::<String>()
        .cloned()
        .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "panic".into())
}

fn fuzz(fmt: Fmt) {
    let dir = work_dir(fmt);
    let path = dir.join(fmt.file_name());
    let seeds = seeds(fmt, &dir);
    for (k, s) in seeds.iter().enumerate() {
        std::fs::write(&path, s).unwrap();
        if let Err(e) = read(fmt, &path, &small_limits(), None) {
            panic!("{fmt:?} seed {k} does not read: {e}");
        }
    }
    // Watchdog: a case running for 20 s is a hang; its input is on disk.
    let started_ms = Arc::new(AtomicU64::new(0));
    let done = Arc::new(AtomicBool::new(false));
    let t0 = Instant::now();
    {
        let (started_ms, done, path) = (started_ms.clone(), done.clone(), path.clone());
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(500));
                let s = started_ms.load(Ordering::Relaxed);
                let now = t0.elapsed().as_millis() as u64;
                if s > 0 && now.saturating_sub(s) > 20_000 && !done.load(Ordering::Relaxed) {
                    eprintln!("{fmt:?}: a read hung for 20 s; input {}", path.display());
                    std::process::abort();
                }
            }
        });
    }
    let only: Option<u64> = std::env::var("RHINOMORPH_FUZZ_CASE")
        .ok()
        .and_then(|s| s.parse().ok());
    let base = fnv(&format!("{fmt:?}"));
    let (mut ok, mut failed, mut max_peak) = (0u64, 0u64, 0usize);
    let mut failures: Vec<String> = Vec::new();
    let total = cases();
    for case in 0..total {
        if only.is_some_and(|k| k != case) {
            continue;
        }
        let mut rng = Rng::new(base ^ case.wrapping_mul(0x2545_F491_4F6C_DD1D));
        let seed = &seeds[rng.below(seeds.len())];
        let bytes = mutate(fmt, seed, &mut rng);
        let default_limits = rng.chance(1, 2);
        let units = if rng.chance(1, 2) {
            Some(Units::Mm)
        } else {
            None
        };
        let limits = if default_limits {
            ReadLimits::default()
        } else {
            small_limits()
        };
        std::fs::write(&path, &bytes).unwrap();
        started_ms.store(t0.elapsed().as_millis() as u64 + 1, Ordering::Relaxed);
        let (r, peak) = tracked(|| {
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                read(fmt, &path, &limits, units)
            }))
        });
        started_ms.store(0, Ordering::Relaxed);
        max_peak = max_peak.max(peak);
        let problem = match r {
            Err(p) => Some(format!("panicked: {}", panic_text(p))),
            Ok(_) if peak > BUDGET => Some(format!(
                "allocated {peak} bytes at peak (budget {BUDGET}, {} limits)",
                if default_limits { "default" } else { "small" }
            )),
            Ok(Ok(())) => {
                ok += 1;
                None
            }
            Ok(Err(msg)) => {
                failed += 1;
                // The message names the file read (or, for a study, the file
                // of the study folder it refers to).
                let named =
                    msg.contains(&*path.to_string_lossy()) || msg.contains(&*dir.to_string_lossy());
                (!named).then(|| format!("error does not name the file: {msg}"))
            }
        };
        if let Some(p) = problem {
            let crash = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
                .join("fuzz-mutations/crashes")
                .join(format!("{fmt:?}-{case}-{}", fmt.file_name()));
            std::fs::create_dir_all(crash.parent().unwrap()).unwrap();
            std::fs::write(&crash, &bytes).unwrap();
            failures.push(format!(
                "case {case} (RHINOMORPH_FUZZ_CASE={case}): {p}; input {}",
                crash.display()
            ));
        }
    }
    done.store(true, Ordering::Relaxed);
    if failures.is_empty() {
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir(dir.parent().unwrap());
    }
    eprintln!(
        "fuzz_mutations {fmt:?}: {total} cases, {ok} read, {failed} refused with an error, \
         peak heap {:.2} MiB, {:.2} s",
        max_peak as f64 / f64::from(1 << 20),
        t0.elapsed().as_secs_f64()
    );
    assert!(
        failures.is_empty(),
        "{fmt:?}: {} failing cases:\n{}",
        failures.len(),
        failures
            .iter()
            .take(20)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n")
    );
    // The mutations must not all be trivially refused (or all accepted).
    if only.is_none() && total >= 1000 {
        assert!(ok > 0 && failed > 0, "{fmt:?}: {ok} read, {failed} refused");
    }
}

macro_rules! fuzz_tests {
    ($($name:ident => $fmt:ident),* $(,)?) => {
        $(#[test] fn $name() { fuzz(Fmt::$fmt); })*
    };
}

fuzz_tests! {
    mutate_nrrd_raw => NrrdRaw,
    mutate_nrrd_gzip => NrrdGzip,
    mutate_nrrd_ascii => NrrdAscii,
    mutate_nifti => Nii,
    mutate_nifti_gz => NiiGz,
    mutate_pbm => Pbm,
    mutate_landmark_csv => LandmarkCsv,
    mutate_markups_json => MrkJson,
    mutate_fcsv => Fcsv,
    mutate_stl_ascii => StlAscii,
    mutate_stl_binary => StlBinary,
    mutate_obj => Obj,
    mutate_ply_ascii => PlyAscii,
    mutate_ply_binary => PlyBinary,
    mutate_gltf => Gltf,
    mutate_glb => Glb,
    mutate_study => Study,
}

// ------------------------------------------------------------ gzip bombs

/// A gzip stream of `n` zero bytes, written without holding them in memory.
fn gzip_zeros(n: usize) -> Vec<u8> {
    let mut e = GzEncoder::new(Vec::new(), Compression::best());
    let block = vec![0u8; 1 << 20];
    let mut left = n;
    while left > 0 {
        let k = left.min(block.len());
        e.write_all(&block[..k]).unwrap();
        left -= k;
    }
    e.finish().unwrap()
}

fn nrrd_gzip_header(sizes: &str, kind: &str) -> Vec<u8> {
    format!(
        "NRRD0004\ntype: {kind}\ndimension: 3\nspace: left-posterior-superior\nsizes: {sizes}\n\
         space directions: (1,0,0) (0,1,0) (0,0,1)\nkinds: domain domain domain\n\
         endian: little\nencoding: gzip\nspace origin: (0,0,0)\n\n"
    )
    .into_bytes()
}

/// NIfTI-1 header (348 bytes + 4 extension bytes) claiming `dims` uint8 samples.
fn nifti_header(dims: [i16; 3]) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    let dim: [i16; 8] = [3, dims[0], dims[1], dims[2], 1, 1, 1, 1];
    for (k, d) in dim.iter().enumerate() {
        h[40 + 2 * k..42 + 2 * k].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&2i16.to_le_bytes()); // uint8
    h[72..74].copy_from_slice(&8i16.to_le_bytes());
    for k in 0..8 {
        h[76 + 4 * k..80 + 4 * k].copy_from_slice(&1f32.to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes());
    h[344..348].copy_from_slice(b"n+1\0");
    h
}

fn check_bomb(
    what: &str,
    name: &str,
    bytes: &[u8],
    expect: &str,
    max_peak: usize,
    max_secs: f64,
) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).unwrap();
    let t = Instant::now();
    let fmt = if name.ends_with(".nrrd") {
        Fmt::NrrdGzip
    } else {
        Fmt::NiiGz
    };
    let (r, peak) = tracked(|| read(fmt, &p, &ReadLimits::default(), None));
    let secs = t.elapsed().as_secs_f64();
    let msg = r.expect_err(what);
    eprintln!(
        "{what}: file {} bytes, peak heap {:.2} MiB, {secs:.2} s: {msg}",
        bytes.len(),
        peak as f64 / f64::from(1 << 20)
    );
    assert!(msg.contains(&*p.to_string_lossy()), "{what}: {msg}");
    assert!(msg.contains(expect), "{what}: expected `{expect}` in {msg}");
    assert!(
        peak <= max_peak,
        "{what}: allocated {peak} bytes, more than {max_peak}"
    );
    assert!(secs < max_secs, "{what}: took {secs:.2} s");
    msg
}

#[test]
fn gzip_bomb_claiming_1e12_voxels_is_refused_before_allocating() {
    // 64 MiB of zeros behind a header claiming 10^12 samples.
    let zeros = gzip_zeros(64 << 20);
    let mut f = nrrd_gzip_header("10000 10000 10000", "uchar");
    f.extend(&zeros);
    check_bomb(
        "NRRD 10^12",
        "bomb.nrrd",
        &f,
        "header claims 1000000000000 samples",
        1 << 20,
        2.0,
    );
    let mut n = nifti_header([10000, 10000, 10000]);
    n.extend(vec![0u8; 1 << 16]);
    check_bomb(
        "NIfTI.gz 10^12",
        "bomb.nii.gz",
        &gzip(&n),
        "header claims 1000000000000 samples",
        1 << 20,
        2.0,
    );
}

#[test]
fn claim_within_the_limit_over_a_short_stream_allocates_with_the_data() {
    // 512^3 = 1.3e8 samples (under the default limit of 2^30) with 1 MiB of data.
    let mut f = nrrd_gzip_header("512 512 512", "uchar");
    f.extend(gzip_zeros(1 << 20));
    check_bomb("NRRD short", "short.nrrd", &f, "truncated", 8 << 20, 2.0);
    let mut n = nifti_header([512, 512, 512]);
    n.extend(vec![0u8; 1 << 20]);
    check_bomb(
        "NIfTI.gz short",
        "short.nii.gz",
        &gzip(&n),
        "truncated",
        8 << 20,
        2.0,
    );
}

#[test]
fn stream_decompressing_beyond_the_claim_is_cut_off_at_the_claim() {
    // Claims 128^3 = 2 MiB; the stream holds 256 MiB of zeros (~250 kB gzip,
    // a ratio of ~1000, normal for label volumes).
    let zeros = gzip_zeros(256 << 20);
    let mut f = nrrd_gzip_header("128 128 128", "uchar");
    f.extend(&zeros);
    check_bomb(
        "NRRD overfull",
        "over.nrrd",
        &f,
        "more than the 2097152 bytes",
        12 << 20,
        2.0,
    );
    let mut n = nifti_header([128, 128, 128]);
    n.extend(vec![0u8; 16 << 20]);
    check_bomb(
        "NIfTI.gz overfull",
        "over.nii.gz",
        &gzip(&n),
        "more than the 2097152 bytes",
        12 << 20,
        2.0,
    );
}

#[test]
fn mesh_headers_claiming_huge_counts_are_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let o = MeshReadOptions {
        units: Some(Units::Mm),
        limits: ReadLimits::default(),
    };
    // Binary STL claiming 4e9 triangles in an 84-byte file.
    let mut stl = vec![0u8; 84];
    stl[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
    // PLY claiming 10^12 vertices.
    let ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\n\
        property float x\nproperty float y\nproperty float z\nelement face 1\n\
        property list uchar int vertex_indices\nend_header\n"
        .to_vec();
    // glTF accessor claiming 4e9 vertices over a 36-byte buffer.
    let gltf = br#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA"}],
        "bufferViews":[{"buffer":0,"byteLength":36}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":4294967295,"type":"VEC3"}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}],"scene":0}"#
        .to_vec();
    for (name, bytes) in [("huge.stl", stl), ("huge.ply", ply), ("huge.gltf", gltf)] {
        let p = dir.path().join(name);
        std::fs::write(&p, &bytes).unwrap();
        let (r, peak) = tracked(|| read_mesh(&p, &o).map(drop).map_err(|e| e.to_string()));
        let msg = r.expect_err(name);
        eprintln!("{name}: peak heap {peak} bytes: {msg}");
        assert!(msg.contains(name), "{msg}");
        assert!(peak < 1 << 20, "{name}: allocated {peak} bytes");
    }
}
