//! glTF 2.0 in (`.gltf` JSON with `data:` or adjacent-file buffers, `.glb`),
//! with the `gltf` crate for the document and its validation.
//!
//! Every triangle primitive of every mesh instanced by the default scene (or
//! the first scene; or, with no scene, every mesh untransformed) is placed by
//! its node's world transform and merged into one mesh. Accessors are read
//! here with checked bounds (not by the crate's iterators, which assume
//! well-formed strides); sparse accessors are not supported.
//!
//! Units and axes: glTF is metres with +Y up. rhinomorph's glTF export uses
//! +Y = superior, +Z = anterior, +X = patient left (ARCHITECTURE.md), so a
//! position (X, Y, Z) is read as (x, y, z) = (X, −Z, Y) in the aligned frame
//! (+y posterior, +z superior): a proper rotation, winding is kept. Units
//! default to metres (converted to mm) unless the caller states otherwise.

use super::{RawMesh, check_count};
use crate::io::error::Problem;
use crate::io::limits::ReadLimits;
use crate::mesh::Units;
use base64::Engine;
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::{Mode, Semantic};
use nalgebra::{Matrix4, Vector4};
use std::path::Path;

fn format(message: impl Into<String>) -> Problem {
    Problem::Format {
        format: "glTF",
        message: message.into(),
    }
}

/// Deepest node hierarchy accepted.
const MAX_DEPTH: usize = 64;

/// Parses glTF or GLB bytes; relative buffer URIs are read from `dir`.
pub(crate) fn parse(bytes: &[u8], dir: &Path, limits: &ReadLimits) -> Result<RawMesh, Problem> {
    let g = gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| format(e.to_string()))?;
    // gltf-json 1.4.1's validation indexes the POSITION accessor without a
    // bounds check (a panic on a bad index: tests/regressions/): check it
    // first, then validate.
    let root = g.document.into_json();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (k, prim) in mesh.primitives.iter().enumerate() {
            for (semantic, acc) in &prim.attributes {
                if acc.value() >= root.accessors.len() {
                    return Err(format(format!(
                        "meshes[{m}].primitives[{k}].attributes.{semantic:?}: accessor {} does \
                         not exist ({} accessors)",
                        acc.value(),
                        root.accessors.len()
                    )));
                }
            }
        }
    }
    let g = gltf::Gltf {
        document: gltf::Document::from_json(root).map_err(|e| format(e.to_string()))?,
        blob: g.blob,
    };
    let buffers = load_buffers(&g, dir)?;
    let doc = &g.document;
    let mut out = RawMesh {
        units: Some(Units::M),
        ..Default::default()
    };
    let mut visited = vec![false; doc.nodes().len()];
    let scene = doc.default_scene().or_else(|| doc.scenes().next());
    match scene {
        Some(s) => {
            for node in s.nodes() {
                visit(
                    node,
                    Matrix4::identity(),
                    0,
                    &mut visited,
                    &buffers,
                    limits,
                    &mut out,
                )?;
            }
        }
        None => {
            for mesh in doc.meshes() {
                add_mesh(&mesh, &Matrix4::identity(), &buffers, limits, &mut out)?;
            }
        }
    }
    Ok(out)
}

fn load_buffers(g: &gltf::Gltf, dir: &Path) -> Result<Vec<Vec<u8>>, Problem> {
    let mut out = Vec::new();
    for b in g.document.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => g.blob.clone().ok_or_else(|| {
                format(format!(
                    "buffer {} refers to a missing GLB BIN chunk",
                    b.index()
                ))
            })?,
            gltf::buffer::Source::Uri(uri) => {
                if let Some(rest) = uri.strip_prefix("data:") {
                    let (_, payload) = rest.split_once(";base64,").ok_or_else(|| {
                        format(format!(
                            "buffer {}: only base64 data URIs are supported",
                            b.index()
                        ))
                    })?;
                    base64::engine::general_purpose::STANDARD
                        .decode(payload)
                        .map_err(|e| format(format!("buffer {}: bad base64: {e}", b.index())))?
                } else if uri.contains("://") || uri.starts_with('/') || uri.contains('\\') {
                    return Err(Problem::Unsupported(format!(
                        "buffer {} URI `{uri}` (only data: URIs and relative file names)",
                        b.index()
                    )));
                } else {
                    let p = dir.join(uri);
                    std::fs::read(&p).map_err(|e| {
                        Problem::Content(format!(
                            "buffer {}: cannot read `{}`: {e}",
                            b.index(),
                            p.display()
                        ))
                    })?
                }
            }
        };
        if data.len() < b.length() {
            return Err(Problem::Truncated {
                expected: b.length() as u64,
                actual: data.len() as u64,
            });
        }
        out.push(data);
    }
    Ok(out)
}

fn visit(
    node: gltf::Node<'_>,
    parent: Matrix4<f64>,
    depth: usize,
    visited: &mut [bool],
    buffers: &[Vec<u8>],
    limits: &ReadLimits,
    out: &mut RawMesh,
) -> Result<(), Problem> {
    if depth > MAX_DEPTH {
        return Err(format(format!("node hierarchy deeper than {MAX_DEPTH}")));
    }
    let seen = visited
        .get_mut(node.index())
        .ok_or_else(|| format("node index out of range"))?;
    if *seen {
        return Err(format(format!(
            "node {} is reached twice (not a tree)",
            node.index()
        )));
    }
    *seen = true;
    let m = node.transform().matrix();
    let local = Matrix4::from_fn(|r, c| f64::from(m[c][r]));
    let world = parent * local;
    if let Some(mesh) = node.mesh() {
        add_mesh(&mesh, &world, buffers, limits, out)?;
    }
    for child in node.children() {
        visit(child, world, depth + 1, visited, buffers, limits, out)?;
    }
    Ok(())
}

fn add_mesh(
    mesh: &gltf::Mesh<'_>,
    world: &Matrix4<f64>,
    buffers: &[Vec<u8>],
    limits: &ReadLimits,
    out: &mut RawMesh,
) -> Result<(), Problem> {
    let flips = world.fixed_view::<3, 3>(0, 0).determinant() < 0.0;
    for prim in mesh.primitives() {
        let what = format!("mesh {} primitive {}", mesh.index(), prim.index());
        match prim.mode() {
            Mode::Triangles => {}
            other => {
                return Err(Problem::Unsupported(format!(
                    "{what}: mode {other:?} (only TRIANGLES are read)"
                )));
            }
        }
        let pos = prim
            .get(&Semantic::Positions)
            .ok_or_else(|| format(format!("{what}: no POSITION attribute")))?;
        if pos.data_type() != DataType::F32 || pos.dimensions() != Dimensions::Vec3 {
            return Err(format(format!("{what}: POSITION must be float VEC3")));
        }
        let raw = accessor_bytes(&pos, 12, buffers, limits, &what)?;
        let base = u32::try_from(out.vertices.len())
            .map_err(|_| format("more vertices than a u32 index can address"))?;
        let count = pos.count();
        for item in raw.iter() {
            let f = |k: usize| {
                f64::from(f32::from_le_bytes([
                    item[k],
                    item[k + 1],
                    item[k + 2],
                    item[k + 3],
                ]))
            };
            let p = world * Vector4::new(f(0), f(4), f(8), 1.0);
            out.vertices.push([p.x, -p.z, p.y]);
        }
        let indices: Vec<u32> = match prim.indices() {
            None => (0..count as u32).collect(),
            Some(acc) => {
                if acc.dimensions() != Dimensions::Scalar {
                    return Err(format(format!("{what}: indices must be SCALAR")));
                }
                let size = match acc.data_type() {
                    DataType::U8 => 1,
                    DataType::U16 => 2,
                    DataType::U32 => 4,
                    t => return Err(format(format!("{what}: indices of type {t:?}"))),
                };
                let raw = accessor_bytes(&acc, size, buffers, limits, &what)?;
                raw.iter()
                    .map(|b| match size {
                        1 => u32::from(b[0]),
                        2 => u32::from(u16::from_le_bytes([b[0], b[1]])),
                        _ => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
                    })
                    .collect()
            }
        };
        if indices.len() % 3 != 0 {
            return Err(format(format!(
                "{what}: {} indices, not a multiple of 3",
                indices.len()
            )));
        }
        for t in indices.chunks_exact(3) {
            for &i in t {
                if i as usize >= count {
                    return Err(format(format!(
                        "{what}: index {i} out of range ({count} vertices)"
                    )));
                }
            }
            let t = if flips {
                [t[0], t[2], t[1]]
            } else {
                [t[0], t[1], t[2]]
            };
            out.faces.push(t.map(|i| i + base));
        }
    }
    Ok(())
}

/// The accessor's elements as byte slices of `size` bytes, bounds-checked.
struct Strided<'a> {
    data: &'a [u8],
    stride: usize,
    size: usize,
    count: usize,
}

impl<'a> Strided<'a> {
    fn iter(&self) -> impl Iterator<Item = &'a [u8]> + '_ {
        (0..self.count).map(move |k| &self.data[k * self.stride..k * self.stride + self.size])
    }
}

fn accessor_bytes<'a>(
    acc: &gltf::Accessor<'_>,
    size: usize,
    buffers: &'a [Vec<u8>],
    limits: &ReadLimits,
    what: &str,
) -> Result<Strided<'a>, Problem> {
    if acc.sparse().is_some() {
        return Err(Problem::Unsupported(format!("{what}: sparse accessor")));
    }
    let count = acc.count();
    check_count(count as u128, limits)?;
    let view = acc.view().ok_or_else(|| {
        format(format!(
            "{what}: accessor {} has no buffer view",
            acc.index()
        ))
    })?;
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return Err(format(format!(
            "{what}: byteStride {stride} smaller than the element size {size}"
        )));
    }
    let buffer = buffers
        .get(view.buffer().index())
        .ok_or_else(|| format("buffer index out of range"))?;
    let view_end = view
        .offset()
        .checked_add(view.length())
        .filter(|&e| e <= view.buffer().length() && e <= buffer.len())
        .ok_or_else(|| {
            format(format!(
                "{what}: buffer view {} runs past its buffer",
                view.index()
            ))
        })?;
    let view_data = &buffer[view.offset()..view_end];
    if count == 0 {
        return Ok(Strided {
            data: view_data,
            stride,
            size,
            count,
        });
    }
    let end = (count - 1)
        .checked_mul(stride)
        .and_then(|n| n.checked_add(size))
        .and_then(|n| n.checked_add(acc.offset()))
        .filter(|&e| e <= view_data.len())
        .ok_or_else(|| {
            format(format!(
                "{what}: accessor {} ({count} elements) runs past its buffer view",
                acc.index()
            ))
        })?;
    Ok(Strided {
        data: &view_data[acc.offset()..end],
        stride,
        size,
        count,
    })
}

/// Encodes a mesh (mm, aligned frame) as a minimal glTF: metres, the axis
/// convention above, one buffer. `glb = true` gives a GLB, otherwise a JSON
/// `.gltf` with the buffer as a base64 data URI, or — with `external` — a
/// relative URI naming a file whose bytes are returned too.
pub fn encode(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
    glb: bool,
    external: Option<&str>,
) -> (Vec<u8>, Vec<u8>) {
    crate::io::finite::check_mesh("glTF", vertices);
    let mut bin = Vec::new();
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for v in vertices {
        let p = [v[0] / 1000.0, v[2] / 1000.0, -v[1] / 1000.0].map(|c| c as f32);
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
        for c in p {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    let pos_len = bin.len();
    for t in faces {
        for i in t {
            bin.extend_from_slice(&i.to_le_bytes());
        }
    }
    let idx_len = bin.len() - pos_len;
    let uri = match (glb, external) {
        (true, _) => String::new(),
        (false, Some(name)) => format!(r#","uri":"{name}""#),
        (false, None) => format!(
            r#","uri":"data:application/octet-stream;base64,{}""#,
            base64::engine::general_purpose::STANDARD.encode(&bin)
        ),
    };
    let json = format!(
        r#"{{"asset":{{"version":"2.0","generator":"rhinomorph"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1,"mode":4}}]}}],"buffers":[{{"byteLength":{}{uri}}}],"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":{pos_len},"target":34962}},{{"buffer":0,"byteOffset":{pos_len},"byteLength":{idx_len},"target":34963}}],"accessors":[{{"bufferView":0,"componentType":5126,"count":{},"type":"VEC3","min":[{},{},{}],"max":[{},{},{}]}},{{"bufferView":1,"componentType":5125,"count":{},"type":"SCALAR"}}]}}"#,
        bin.len(),
        vertices.len(),
        lo[0],
        lo[1],
        lo[2],
        hi[0],
        hi[1],
        hi[2],
        faces.len() * 3
    );
    if !glb {
        let ext = if external.is_some() { bin } else { Vec::new() };
        return (json.into_bytes(), ext);
    }
    let mut j = json.into_bytes();
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    (out, Vec::new())
}

/// One named part of a multi-part glTF (a CFD patch): its triangles index
/// the shared vertex list given to [`encode_parts`].
#[derive(Debug, Clone)]
pub struct GltfPart<'a> {
    /// Name of the part's node and mesh.
    pub name: &'a str,
    /// Triangles (indices into the shared vertices), wound outward.
    pub faces: &'a [[u32; 3]],
    /// The node's `extras` (application data).
    pub extras: serde_json::Value,
}

/// The glTF position (metres, glTF axes) of an aligned-frame point in mm:
/// `(X, Y, Z) = (x, z, −y) / 1000` (+X patient left, +Y superior,
/// +Z anterior; a proper rotation, so windings are kept).
pub fn to_gltf_axes(v: [f64; 3]) -> [f64; 3] {
    [v[0] / 1000.0, v[2] / 1000.0, -v[1] / 1000.0]
}

/// Encodes named parts as glTF 2.0 with the `gltf-json` types: one mesh and
/// one node per part (named), each with its own POSITION (metres, glTF axes,
/// with min/max), NORMAL (unit, area-weighted vertex normals of the part's
/// own triangles) and u32 indices; vertices on the border between two parts
/// appear in both with identical positions. `asset_extras` goes to
/// `asset.extras`, each part's `extras` to its node. `glb = true` gives a
/// GLB, otherwise `.gltf` JSON with the buffer as a base64 data URI.
pub fn encode_parts(
    vertices: &[[f64; 3]],
    parts: &[GltfPart<'_>],
    asset_extras: serde_json::Value,
    glb: bool,
) -> Result<Vec<u8>, String> {
    if crate::io::finite::strict() {
        if let Some((i, a, v)) = crate::io::finite::first_non_finite(vertices) {
            return Err(format!(
                "vertex {i} has a non-finite coordinate {} = {v} (no NaN or infinity may reach an output mesh)",
                ["x", "y", "z"][a]
            ));
        }
    }
    use gltf::json::{self, validation::Checked::Valid, validation::USize64};
    let mut root = json::Root {
        asset: json::Asset {
            generator: Some(format!("rhinomorph {}", env!("CARGO_PKG_VERSION"))),
            ..Default::default()
        },
        ..Default::default()
    };
    let mut bin: Vec<u8> = Vec::new();
    let view = |bin: &mut Vec<u8>, bytes: &[u8], target: json::buffer::Target| {
        let offset = bin.len();
        bin.extend_from_slice(bytes);
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: Some(Valid(target)),
            extensions: None,
            extras: Default::default(),
        }
    };
    let accessor = |view: json::Index<json::buffer::View>,
                    count: usize,
                    component: json::accessor::ComponentType,
                    type_: json::accessor::Type,
                    min: Option<serde_json::Value>,
                    max: Option<serde_json::Value>| json::Accessor {
        buffer_view: Some(view),
        byte_offset: Some(USize64(0)),
        count: USize64::from(count),
        component_type: Valid(json::accessor::GenericComponentType(component)),
        extensions: None,
        extras: Default::default(),
        type_: Valid(type_),
        min,
        max,
        name: None,
        normalized: false,
        sparse: None,
    };
    let mut node_ids = Vec::new();
    for part in parts {
        if part.faces.is_empty() {
            return Err(format!("part `{}` has no triangle", part.name));
        }
        // Compact vertex list of the part.
        let mut local = std::collections::HashMap::new();
        let mut used: Vec<u32> = Vec::new();
        let tris: Vec<[u32; 3]> = part
            .faces
            .iter()
            .map(|t| {
                t.map(|i| {
                    *local.entry(i).or_insert_with(|| {
                        used.push(i);
                        (used.len() - 1) as u32
                    })
                })
            })
            .collect();
        let pos: Vec<[f32; 3]> = used
            .iter()
            .map(|&i| to_gltf_axes(vertices[i as usize]).map(|c| c as f32))
            .collect();
        let mut nrm = vec![[0.0f64; 3]; used.len()];
        for t in &tris {
            let [a, b, c] = t.map(|i| {
                let p = pos[i as usize];
                nalgebra::Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
            });
            let n = (b - a).cross(&(c - a));
            for &i in t {
                for k in 0..3 {
                    nrm[i as usize][k] += n[k];
                }
            }
        }
        let nrm: Vec<[f32; 3]> = nrm
            .iter()
            .map(|n| {
                let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                if l > 0.0 && l.is_finite() {
                    let u = n.map(|c| (c / l) as f32);
                    // Renormalise in f32.
                    let l32 = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
                    u.map(|c| c / l32)
                } else {
                    [0.0, 1.0, 0.0]
                }
            })
            .collect();
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in &pos {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let bytes = |v: &[[f32; 3]]| -> Vec<u8> {
            v.iter().flatten().flat_map(|c| c.to_le_bytes()).collect()
        };
        let idx: Vec<u8> = tris
            .iter()
            .flatten()
            .flat_map(|i| i.to_le_bytes())
            .collect();
        let vp = root.push(view(
            &mut bin,
            &bytes(&pos),
            json::buffer::Target::ArrayBuffer,
        ));
        let vn = root.push(view(
            &mut bin,
            &bytes(&nrm),
            json::buffer::Target::ArrayBuffer,
        ));
        let vi = root.push(view(
            &mut bin,
            &idx,
            json::buffer::Target::ElementArrayBuffer,
        ));
        use json::accessor::{ComponentType as C, Type as T};
        let ap = root.push(accessor(
            vp,
            pos.len(),
            C::F32,
            T::Vec3,
            Some(serde_json::json!(lo)),
            Some(serde_json::json!(hi)),
        ));
        let an = root.push(accessor(vn, nrm.len(), C::F32, T::Vec3, None, None));
        let ai = root.push(accessor(vi, tris.len() * 3, C::U32, T::Scalar, None, None));
        let mut attributes = std::collections::BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), ap);
        attributes.insert(Valid(json::mesh::Semantic::Normals), an);
        let mesh = root.push(json::Mesh {
            extensions: None,
            extras: Default::default(),
            name: Some(part.name.to_string()),
            primitives: vec![json::mesh::Primitive {
                attributes,
                extensions: None,
                extras: Default::default(),
                indices: Some(ai),
                material: None,
                mode: Valid(json::mesh::Mode::Triangles),
                targets: None,
            }],
            weights: None,
        });
        node_ids.push(root.push(json::Node {
            mesh: Some(mesh),
            name: Some(part.name.to_string()),
            ..Default::default()
        }));
    }
    root.push(json::Buffer {
        byte_length: USize64::from(bin.len()),
        name: None,
        uri: (!glb).then(|| {
            format!(
                "data:application/octet-stream;base64,{}",
                base64::engine::general_purpose::STANDARD.encode(&bin)
            )
        }),
        extensions: None,
        extras: Default::default(),
    });
    let scene = root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: Some("airway".to_string()),
        nodes: node_ids,
    });
    root.scene = Some(scene);
    // `extras` (the crate's "extras" feature is off): added to the JSON value.
    let mut value = serde_json::to_value(&root).map_err(|e| e.to_string())?;
    value["asset"]["extras"] = asset_extras;
    for (k, part) in parts.iter().enumerate() {
        value["nodes"][k]["extras"] = part.extras.clone();
    }
    let mut j = serde_json::to_vec(&value).map_err(|e| e.to_string())?;
    if !glb {
        return Ok(j);
    }
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let total = 12 + 8 + j.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    Ok(out)
}
