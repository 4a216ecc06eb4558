//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// The `../shared` folder beside the repository (or `$RHINOMORPH_SHARED`).
pub fn shared_root() -> PathBuf {
    match std::env::var_os("RHINOMORPH_SHARED") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"),
    }
}

/// A path under `../shared`, or `None` (with a printed reason) when it is
/// absent. Under CI (`CI=true`) absent data is a test failure, not a skip.
pub fn shared(rel: &str) -> Option<PathBuf> {
    let p = shared_root().join(rel);
    if p.exists() {
        return Some(p);
    }
    if std::env::var("CI").is_ok_and(|v| v == "true" || v == "1") {
        panic!(
            "CI=true but the shared test data {} is missing",
            p.display()
        );
    }
    eprintln!("SKIPPED: shared test data {} is absent", p.display());
    None
}

/// The built `rhinomorph` binary (integration tests run it as a user would).
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_rhinomorph"))
}
