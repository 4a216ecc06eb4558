//! The validated triangle mesh every mesh reader returns ([`TriMesh`]).
//!
//! A `TriMesh` holds vertex positions in **millimetres** (`f64`) and
//! triangles as `u32` vertex indices. Its constructor guarantees:
//!
//! * at least one triangle,
//! * every coordinate finite (a NaN or infinite coordinate is an error naming the vertex),
//! * every index in range,
//! * no two vertices at exactly the same position (exact duplicates — as OBJ
//!   groups, glTF primitives and STL facets produce — are merged, so that
//!   closedness can be judged on the index structure),
//! * no triangle that uses one vertex twice (such degenerate triangles are
//!   dropped and counted), and no vertex that no triangle uses.
//!
//! Closedness, consistent orientation and the enclosed volume are computed,
//! not assumed ([`TriMesh::topology`], [`TriMesh::enclosed_volume`]): a
//! surface read from a file may be open, and `inspect` says so.
//!
//! Units: files rarely state them. Following ARCHITECTURE.md, a mesh whose
//! bounding box is smaller than 1 in every direction is taken to be in metres
//! ([`Units::guess`]); readers refuse it unless the units are given.

use crate::frame::Mm3;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use thiserror::Error;

/// Length unit of a mesh file's coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Units {
    /// Millimetres (rhinomorph's internal unit).
    #[serde(rename = "mm")]
    Mm,
    /// Metres (glTF's unit; some CAD exports).
    #[serde(rename = "m")]
    M,
}

impl Units {
    /// Millimetres per unit.
    pub fn to_mm(self) -> f64 {
        match self {
            Units::Mm => 1.0,
            Units::M => 1000.0,
        }
    }

    /// The units a bounding box of this extent (in file units) suggests:
    /// metres when the largest side is below 1 (a nasal airway is ~100 mm,
    /// i.e. ~0.1 m), millimetres otherwise.
    pub fn guess(extent: [f64; 3]) -> Units {
        if extent.iter().fold(0.0f64, |m, &e| m.max(e)) < 1.0 {
            Units::M
        } else {
            Units::Mm
        }
    }

    /// `"mm"` or `"m"`.
    pub fn name(self) -> &'static str {
        match self {
            Units::Mm => "mm",
            Units::M => "m",
        }
    }
}

impl fmt::Display for Units {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Units {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "mm" | "millimetre" | "millimeter" | "millimetres" | "millimeters" => Ok(Units::Mm),
            "m" | "metre" | "meter" | "metres" | "meters" => Ok(Units::M),
            other => Err(format!("unknown units `{other}` (expected `mm` or `m`)")),
        }
    }
}

/// Why a set of vertices and triangles is not a valid [`TriMesh`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MeshError {
    /// No triangle (or only degenerate ones).
    #[error("the mesh is empty: {vertices} vertices and no usable triangle")]
    Empty {
        /// Vertices present.
        vertices: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("vertex {vertex} (0-based) has a non-finite coordinate {axis} = {value}")]
    NonFinite {
        /// 0-based vertex index.
        vertex: usize,
        /// `x`, `y` or `z`.
        axis: char,
        /// The value found.
        value: f64,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error("triangle {face} (0-based) refers to vertex {index}, but there are only {vertices}")]
    IndexOutOfRange {
        /// 0-based triangle index.
        face: usize,
        /// The index found.
        index: u64,
        /// Number of vertices.
        vertices: usize,
    },
    /// More vertices than `u32` indices can address.
    #[error("{0} vertices: more than a u32 index can address")]
    TooManyVertices(usize),
}

/// What the constructor changed while validating.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Repairs {
    /// Vertices merged into an identical earlier vertex.
    pub merged_vertices: usize,
    /// Triangles dropped because they used one vertex twice.
    pub dropped_degenerate_faces: usize,
    /// Vertices dropped because no triangle used them.
    pub dropped_unused_vertices: usize,
}

/// Edge structure of a mesh: whether it bounds a solid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Topology {
    /// Undirected edges.
    pub edges: usize,
    /// Edges used by exactly one triangle (a hole's rim).
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub non_manifold_edges: usize,
    /// Edges traversed twice in the same direction (two neighbours disagree
    /// on which side is out).
    pub inconsistent_edges: usize,
    /// Every edge is shared by exactly two triangles (a watertight, edge-manifold surface).
    pub closed: bool,
    /// No directed edge is used twice: neighbouring triangles agree on orientation.
    pub consistently_oriented: bool,
}

/// A validated triangle mesh in millimetres (see the module docs for the guarantees).
#[derive(Debug, Clone, PartialEq)]
pub struct TriMesh {
    vertices: Vec<[f64; 3]>,
    faces: Vec<[u32; 3]>,
    source_units: Units,
    repairs: Repairs,
}

/// First-occurrence index of every vertex position (the vertex merge of
/// [`TriMesh::new`]): an open-addressing table of vertex indices, linear
/// probing, at most half full, keyed by the bit patterns of the position
/// (`+0.0` and `−0.0` alike). Eight bytes a slot (index and hash tag), a
/// third of a map holding the keys.
fn first_occurrences(vertices: &[[f64; 3]]) -> Vec<u32> {
    let key = |v: &[f64; 3]| v.map(|c| if c == 0.0 { 0u64 } else { c.to_bits() });
    let hash = |k: [u64; 3]| {
        // Multiply–xorshift mix (splitmix64 finaliser) of the three words.
        let mut h = k[0].wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ k[1].wrapping_mul(0xc2b2_ae3d_27d4_eb4f)
            ^ k[2].wrapping_mul(0x1656_67b1_9e37_79f9);
        h ^= h >> 31;
        h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        h ^= h >> 27;
        h = h.wrapping_mul(0x94d0_49bb_1331_11eb);
        h ^ (h >> 31)
    };
    let cap = (2 * vertices.len()).next_power_of_two().max(16);
    let mask = cap - 1;
    // A slot holds the index in its low 32 bits and the hash's high 32 bits
    // above, so that a probe rarely has to fetch a vertex to compare keys.
    // Vertex indices are < u32::MAX (checked by the caller): all ones is free.
    let mut slots = vec![u64::MAX; cap];
    let mut first = Vec::with_capacity(vertices.len());
    for (i, v) in vertices.iter().enumerate() {
        let k = key(v);
        let hk = hash(k);
        let tag = hk & !0xffff_ffff;
        let mut h = hk as usize & mask;
        let e = loop {
            let s = slots[h];
            if s == u64::MAX {
                slots[h] = tag | i as u64;
                break i as u32;
            }
            let j = s as u32;
            if s & !0xffff_ffff == tag && key(&vertices[j as usize]) == k {
                break j;
            }
            h = (h + 1) & mask;
        };
        first.push(e);
    }
    first
}

impl TriMesh {
    /// Validates vertices (mm) and triangles into a mesh: checks finiteness and
    /// index range, merges exactly coincident vertices, drops degenerate
    /// triangles and unused vertices.
    pub fn new(vertices: Vec<[f64; 3]>, faces: Vec<[u32; 3]>) -> Result<Self, MeshError> {
        Self::from_file_units(vertices, faces, Units::Mm)
    }

    /// As [`TriMesh::new`] for coordinates in `units`; they are converted to mm.
    pub fn from_file_units(
        vertices: Vec<[f64; 3]>,
        faces: Vec<[u32; 3]>,
        units: Units,
    ) -> Result<Self, MeshError> {
        let mut m = Self::validate(vertices, faces)?;
        m.scale(units.to_mm());
        m.source_units = units;
        Ok(m)
    }

    fn validate(vertices: Vec<[f64; 3]>, faces: Vec<[u32; 3]>) -> Result<Self, MeshError> {
        if u32::try_from(vertices.len()).is_err() {
            return Err(MeshError::TooManyVertices(vertices.len()));
        }
        for (i, v) in vertices.iter().enumerate() {
            for (a, &c) in v.iter().enumerate() {
                if !c.is_finite() {
                    return Err(MeshError::NonFinite {
                        vertex: i,
                        axis: ['x', 'y', 'z'][a],
                        value: c,
                    });
                }
            }
        }
        let n = vertices.len();
        for (f, t) in faces.iter().enumerate() {
            for &i in t {
                if i as usize >= n {
                    return Err(MeshError::IndexOutOfRange {
                        face: f,
                        index: u64::from(i),
                        vertices: n,
                    });
                }
            }
        }
        // Merge exactly coincident vertices (+0.0 and -0.0 are the same position).
        let remap = first_occurrences(&vertices);
        let merged = remap
            .iter()
            .enumerate()
            .filter(|&(i, &e)| e as usize != i)
            .count();
        let mut kept_faces = Vec::with_capacity(faces.len());
        let mut dropped = 0usize;
        for t in &faces {
            let t = t.map(|i| remap[i as usize]);
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                dropped += 1;
            } else {
                kept_faces.push(t);
            }
        }
        // Compact: keep used vertices in their original order.
        let mut new_index = vec![u32::MAX; n];
        for t in &kept_faces {
            for &i in t {
                new_index[i as usize] = 0;
            }
        }
        let mut kept_vertices = Vec::with_capacity(n);
        for (i, v) in vertices.iter().enumerate() {
            if new_index[i] == 0 {
                new_index[i] = kept_vertices.len() as u32;
                kept_vertices.push(*v);
            }
        }
        for t in &mut kept_faces {
            *t = t.map(|i| new_index[i as usize]);
        }
        if kept_faces.is_empty() {
            return Err(MeshError::Empty { vertices: n });
        }
        let unused = n - merged - kept_vertices.len();
        Ok(Self {
            vertices: kept_vertices,
            faces: kept_faces,
            source_units: Units::Mm,
            repairs: Repairs {
                merged_vertices: merged,
                dropped_degenerate_faces: dropped,
                dropped_unused_vertices: unused,
            },
        })
    }

    fn scale(&mut self, factor: f64) {
        if factor != 1.0 {
            for v in &mut self.vertices {
                *v = v.map(|c| c * factor);
            }
        }
    }

    /// Vertex positions in mm.
    pub fn vertices(&self) -> &[[f64; 3]] {
        &self.vertices
    }

    /// Triangles (indices into [`TriMesh::vertices`]).
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    /// Units the source coordinates were in (they are stored in mm).
    pub fn source_units(&self) -> Units {
        self.source_units
    }

    /// What validation merged or dropped.
    pub fn repairs(&self) -> Repairs {
        self.repairs
    }

    /// Axis-aligned bounding box `(min, max)` in mm.
    pub fn bbox(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for v in &self.vertices {
            for a in 0..3 {
                lo[a] = lo[a].min(v[a]);
                hi[a] = hi[a].max(v[a]);
            }
        }
        (lo, hi)
    }

    /// Side lengths of the bounding box in mm.
    pub fn extent_mm(&self) -> [f64; 3] {
        let (lo, hi) = self.bbox();
        [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]]
    }

    /// Edge structure: boundary, non-manifold and inconsistently oriented edges.
    pub fn topology(&self) -> Topology {
        // (low, high, forward?) for every half-edge, sorted to group by edge.
        let mut half: Vec<(u32, u32, bool)> = Vec::with_capacity(self.faces.len() * 3);
        for t in &self.faces {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                half.push((a.min(b), a.max(b), a < b));
            }
        }
        half.sort_unstable();
        let (mut edges, mut boundary, mut nonmanifold, mut inconsistent) = (0, 0, 0, 0);
        let mut i = 0;
        while i < half.len() {
            let mut j = i;
            let (mut fwd, mut bwd) = (0usize, 0usize);
            while j < half.len() && half[j].0 == half[i].0 && half[j].1 == half[i].1 {
                if half[j].2 {
                    fwd += 1;
                } else {
                    bwd += 1;
                }
                j += 1;
            }
            edges += 1;
            match fwd + bwd {
                1 => boundary += 1,
                2 => {}
                _ => nonmanifold += 1,
            }
            if fwd > 1 || bwd > 1 {
                inconsistent += 1;
            }
            i = j;
        }
        Topology {
            edges,
            boundary_edges: boundary,
            non_manifold_edges: nonmanifold,
            inconsistent_edges: inconsistent,
            closed: boundary == 0 && nonmanifold == 0,
            consistently_oriented: inconsistent == 0,
        }
    }

    /// Signed volume by the divergence theorem, Σ v₀·(v₁×v₂)/6 over the
    /// triangles (taken about the bounding-box centre for accuracy): positive
    /// when the triangles wind counter-clockwise seen from outside (normals out).
    /// Meaningful only for a closed, consistently oriented mesh.
    pub fn signed_volume(&self) -> Mm3 {
        let (lo, hi) = self.bbox();
        let c = [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a]));
        let p = |i: u32| {
            let v = self.vertices[i as usize];
            [v[0] - c[0], v[1] - c[1], v[2] - c[2]]
        };
        let mut six_v = 0.0;
        for t in &self.faces {
            let (a, b, d) = (p(t[0]), p(t[1]), p(t[2]));
            let cross = [
                b[1] * d[2] - b[2] * d[1],
                b[2] * d[0] - b[0] * d[2],
                b[0] * d[1] - b[1] * d[0],
            ];
            six_v += a[0] * cross[0] + a[1] * cross[1] + a[2] * cross[2];
        }
        Mm3(six_v / 6.0)
    }

    /// The volume the surface encloses, when it is closed and consistently
    /// oriented (`None` otherwise); always positive.
    pub fn enclosed_volume(&self) -> Option<Mm3> {
        let t = self.topology();
        (t.closed && t.consistently_oriented).then(|| Mm3(self.signed_volume().0.abs()))
    }

    /// The same surface with every triangle's winding reversed.
    pub fn flipped(&self) -> Self {
        let mut m = self.clone();
        for t in &mut m.faces {
            t.swap(1, 2);
        }
        m
    }

    /// Summary for `inspect --json`.
    pub fn summary(&self, file: &str, format: &str) -> MeshSummary {
        let (lo, hi) = self.bbox();
        let extent = self.extent_mm();
        let raw_extent = extent.map(|e| e / self.source_units.to_mm());
        let topo = self.topology();
        let signed = self.signed_volume().0;
        let volume = (topo.closed && topo.consistently_oriented).then_some(signed.abs());
        MeshSummary {
            file: file.to_string(),
            format: format.to_string(),
            vertices: self.vertices.len(),
            faces: self.faces.len(),
            bbox_min_mm: lo,
            bbox_max_mm: hi,
            bbox_size_mm: extent,
            units: self.source_units,
            units_guess: Units::guess(raw_extent),
            closed: topo.closed,
            consistently_oriented: topo.consistently_oriented,
            boundary_edges: topo.boundary_edges,
            non_manifold_edges: topo.non_manifold_edges,
            inconsistent_edges: topo.inconsistent_edges,
            enclosed_volume_mm3: volume,
            enclosed_volume_ml: volume.map(|v| v / 1000.0),
            normals_outward: volume.map(|_| signed > 0.0),
            repairs: self.repairs,
        }
    }
}

/// The `inspect --json` document of a mesh.
#[derive(Debug, Clone, Serialize)]
pub struct MeshSummary {
    /// The file as given.
    pub file: String,
    /// `stl`, `obj`, `ply`, `gltf` or `glb`.
    pub format: String,
    /// Vertex count (after merging coincident vertices).
    pub vertices: usize,
    /// Triangle count (after dropping degenerate ones).
    pub faces: usize,
    /// Bounding box minimum, mm.
    pub bbox_min_mm: [f64; 3],
    /// Bounding box maximum, mm.
    pub bbox_max_mm: [f64; 3],
    /// Bounding box sides, mm.
    pub bbox_size_mm: [f64; 3],
    /// Units the file was read in.
    pub units: Units,
    /// Units the file's raw coordinates suggest (`m` when the box is < 1).
    pub units_guess: Units,
    /// Every edge shared by exactly two triangles.
    pub closed: bool,
    /// Neighbouring triangles agree on orientation.
    pub consistently_oriented: bool,
    /// Edges of one triangle only.
    pub boundary_edges: usize,
    /// Edges of more than two triangles.
    pub non_manifold_edges: usize,
    /// Edges traversed twice in one direction.
    pub inconsistent_edges: usize,
    /// Enclosed volume in mm³ (closed and consistently oriented meshes only).
    pub enclosed_volume_mm3: Option<f64>,
    /// The same in mL.
    pub enclosed_volume_ml: Option<f64>,
    /// Whether the triangles wind with normals pointing out (closed meshes only).
    pub normals_outward: Option<bool>,
    /// What validation merged or dropped.
    pub repairs: Repairs,
}

impl MeshSummary {
    /// Readable text (the non-JSON `inspect` output).
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(s, "{}: {} triangle mesh", self.file, self.format);
        let _ = writeln!(
            s,
            "  vertices    {}\n  triangles   {}",
            self.vertices, self.faces
        );
        let _ = writeln!(
            s,
            "  bbox        {:?} .. {:?} mm (size {:?} mm)",
            self.bbox_min_mm, self.bbox_max_mm, self.bbox_size_mm
        );
        let _ = writeln!(
            s,
            "  units       read as {} (size suggests {})",
            self.units, self.units_guess
        );
        let _ = writeln!(
            s,
            "  closed      {} ({} boundary, {} non-manifold edges)",
            self.closed, self.boundary_edges, self.non_manifold_edges
        );
        let _ = writeln!(
            s,
            "  oriented    {} ({} inconsistent edges)",
            self.consistently_oriented, self.inconsistent_edges
        );
        match self.enclosed_volume_mm3 {
            Some(v) => {
                let _ = writeln!(s, "  volume      {v:.3} mm³ = {:.3} mL", v / 1000.0);
            }
            None => {
                let _ = writeln!(s, "  volume      (not a closed, oriented surface)");
            }
        }
        s
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// An axis-aligned box `[0,a]×[0,b]×[0,c]` with 8 vertices, 12 outward triangles.
    pub(crate) fn cuboid(a: f64, b: f64, c: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let v = vec![
            [0.0, 0.0, 0.0],
            [a, 0.0, 0.0],
            [a, b, 0.0],
            [0.0, b, 0.0],
            [0.0, 0.0, c],
            [a, 0.0, c],
            [a, b, c],
            [0.0, b, c],
        ];
        let f = vec![
            [0, 2, 1],
            [0, 3, 2], // bottom (z=0), normal -z
            [4, 5, 6],
            [4, 6, 7], // top, +z
            [0, 1, 5],
            [0, 5, 4], // y=0, -y
            [2, 3, 7],
            [2, 7, 6], // y=b, +y
            [1, 2, 6],
            [1, 6, 5], // x=a, +x
            [0, 4, 7],
            [0, 7, 3], // x=0, -x
        ];
        (v, f)
    }

    #[test]
    fn cuboid_is_closed_oriented_with_exact_volume() {
        let (v, f) = cuboid(10.0, 20.0, 30.0);
        let m = TriMesh::new(v, f).unwrap();
        let t = m.topology();
        assert!(t.closed && t.consistently_oriented, "{t:?}");
        assert_eq!(t.edges, 18);
        assert_relative_eq!(m.signed_volume().0, 6000.0, epsilon = 1e-9);
        assert_relative_eq!(m.enclosed_volume().unwrap().0, 6000.0, epsilon = 1e-9);
        assert_relative_eq!(m.flipped().signed_volume().0, -6000.0, epsilon = 1e-9);
        assert_eq!(m.extent_mm(), [10.0, 20.0, 30.0]);
    }

    #[test]
    fn volume_is_translation_invariant_and_matches_a_tetrahedron() {
        // Tetrahedron with legs 3, 4, 5: volume 3·4·5/6 = 10.
        let v = vec![
            [1000.0, 1000.0, 1000.0],
            [1003.0, 1000.0, 1000.0],
            [1000.0, 1004.0, 1000.0],
            [1000.0, 1000.0, 1005.0],
        ];
        let f = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
        let m = TriMesh::new(v, f).unwrap();
        assert!(m.topology().closed);
        assert_relative_eq!(m.signed_volume().0, 10.0, epsilon = 1e-9);
    }

    #[test]
    fn a_hole_and_a_flipped_triangle_are_detected() {
        let (v, mut f) = cuboid(1.0, 1.0, 1.0);
        f.pop();
        let open = TriMesh::new(v.clone(), f.clone()).unwrap();
        let t = open.topology();
        assert!(!t.closed && t.consistently_oriented);
        assert_eq!(t.boundary_edges, 3);
        assert_eq!(open.enclosed_volume(), None);

        let (_, mut f2) = cuboid(1.0, 1.0, 1.0);
        f2[4].swap(1, 2);
        let bad = TriMesh::new(v, f2).unwrap();
        let t = bad.topology();
        assert!(t.closed && !t.consistently_oriented);
        assert_eq!(t.inconsistent_edges, 3);
        assert_eq!(bad.enclosed_volume(), None);
    }

    #[test]
    fn duplicates_are_merged_and_degenerates_dropped() {
        // Two triangles of a "soup" sharing an edge by position only, plus a
        // degenerate one and an unused vertex.
        let v = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 0.0, 0.0],
            [-0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
            [9.0, 9.0, 9.0],
        ];
        let f = vec![[0, 1, 2], [3, 5, 4], [1, 3, 0]];
        let m = TriMesh::new(v, f).unwrap();
        assert_eq!(m.vertices().len(), 4);
        assert_eq!(m.faces(), &[[0, 1, 2], [1, 3, 2]]);
        assert_eq!(
            m.repairs(),
            Repairs {
                merged_vertices: 2,
                dropped_degenerate_faces: 1,
                dropped_unused_vertices: 1
            }
        );
        assert_eq!(m.topology().boundary_edges, 4);
    }

    #[test]
    fn invalid_input_is_an_error_not_a_panic() {
        let nan = TriMesh::new(vec![[0.0, f64::NAN, 0.0]; 3], vec![[0, 1, 2]]);
        assert!(matches!(
            nan,
            Err(MeshError::NonFinite {
                vertex: 0,
                axis: 'y',
                ..
            })
        ));
        assert_eq!(
            TriMesh::new(vec![], vec![]),
            Err(MeshError::Empty { vertices: 0 })
        );
        let out = TriMesh::new(vec![[0.0; 3]; 3], vec![[0, 1, 7]]).unwrap_err();
        assert!(out.to_string().contains("refers to vertex 7"), "{out}");
        // All triangles degenerate → empty.
        assert!(matches!(
            TriMesh::new(vec![[0.0; 3]; 3], vec![[0, 1, 2]]),
            Err(MeshError::Empty { vertices: 3 })
        ));
    }

    #[test]
    fn metres_are_converted_and_guessed() {
        let (v, f) = cuboid(0.05, 0.1, 0.08);
        assert_eq!(Units::guess([0.05, 0.1, 0.08]), Units::M);
        assert_eq!(Units::guess([50.0, 0.1, 0.08]), Units::Mm);
        let m = TriMesh::from_file_units(v, f, Units::M).unwrap();
        assert_relative_eq!(m.extent_mm()[1], 100.0, epsilon = 1e-9);
        assert_relative_eq!(
            m.enclosed_volume().unwrap().0,
            400_000.0,
            max_relative = 1e-12
        );
        let s = m.summary("x.stl", "stl");
        assert_eq!(s.units, Units::M);
        assert_eq!(s.units_guess, Units::M);
        assert_eq!("M".parse::<Units>(), Ok(Units::M));
        assert!("inch".parse::<Units>().is_err());
    }

    #[test]
    fn vertex_merge_table_finds_the_first_occurrence() {
        use rand::{RngExt, SeedableRng};
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        // Many repeats of a few hundred positions, with +0.0 / −0.0 variants.
        let base: Vec<[f64; 3]> = (0..300)
            .map(|_| {
                [
                    r.random_range(-2i32..3) as f64,
                    r.random_range(-1.0..1.0),
                    0.0,
                ]
            })
            .collect();
        let v: Vec<[f64; 3]> = (0..20_000)
            .map(|_| {
                let mut p = base[r.random_range(0..base.len())];
                if r.random_range(0..2) == 0 {
                    p = p.map(|c| if c == 0.0 { -0.0 } else { c });
                }
                p
            })
            .collect();
        let key = |p: &[f64; 3]| p.map(|c| if c == 0.0 { 0u64 } else { c.to_bits() });
        let mut first = std::collections::HashMap::new();
        let expected: Vec<u32> = (0..v.len())
            .map(|i| *first.entry(key(&v[i])).or_insert(i as u32))
            .collect();
        assert_eq!(first_occurrences(&v), expected);
        assert!(first.len() <= 300 && first.len() > 200);
    }
}
