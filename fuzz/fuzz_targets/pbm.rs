#![no_main]
//! Fuzz target: PBM (P1, P4).
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let p = common::scratch("pbm", data);
    common::names_file(
        rhinomorph::io::pbm::read(&p, &common::limits()).map(drop),
        &p,
    );
});
