#![no_main]
//! Fuzz target: landmark files; the first byte picks the format (CSV, Slicer .mrk.json, .fcsv).
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let Some((&k, rest)) = data.split_first() else {
        return;
    };
    let ext = ["csv", "mrk.json", "fcsv"][usize::from(k) % 3];
    let p = common::scratch(ext, rest);
    common::names_file(rhinomorph::io::landmarks::read_landmarks(&p).map(drop), &p);
});
