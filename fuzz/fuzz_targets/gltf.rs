#![no_main]
//! Fuzz target: glTF 2.0, JSON (.gltf) or binary (.glb) by the first byte.
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let Some((&k, rest)) = data.split_first() else {
        return;
    };
    let p = common::scratch(if k & 1 == 1 { "glb" } else { "gltf" }, rest);
    let o = rhinomorph::io::mesh::MeshReadOptions {
        units: None,
        limits: common::limits(),
    };
    common::names_file(rhinomorph::io::mesh::read_mesh(&p, &o).map(drop), &p);
});
