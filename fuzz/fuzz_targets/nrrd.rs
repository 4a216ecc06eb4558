#![no_main]
//! Fuzz target: NRRD (raw, gzip, ascii; attached header).
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let p = common::scratch("nrrd", data);
    common::names_file(
        rhinomorph::io::nrrd::read(&p, &common::limits()).map(drop),
        &p,
    );
});
