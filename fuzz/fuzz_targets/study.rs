#![no_main]
//! Fuzz target: study TOML files (the files it names need not exist).
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let p = common::scratch("toml", data);
    common::names_file(rhinomorph::study::Study::from_file(&p).map(drop), &p);
});
