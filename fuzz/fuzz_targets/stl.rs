#![no_main]
//! Fuzz target: stl meshes (with and without the units rule).
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let Some((&k, rest)) = data.split_first() else {
        return;
    };
    let p = common::scratch("stl", rest);
    let o = rhinomorph::io::mesh::MeshReadOptions {
        units: (k & 1 == 1).then_some(rhinomorph::mesh::Units::Mm),
        limits: common::limits(),
    };
    common::names_file(rhinomorph::io::mesh::read_mesh(&p, &o).map(drop), &p);
});
