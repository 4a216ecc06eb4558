#![no_main]
//! Fuzz target: NIfTI-1 (.nii, and .nii.gz: gzip is detected from the bytes).
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let p = common::scratch("nii", data);
    common::names_file(
        rhinomorph::io::nifti::read(&p, &common::limits()).map(drop),
        &p,
    );
});
