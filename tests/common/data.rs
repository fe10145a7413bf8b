//! Where the tests find real data, for the binary's tests and core's alike (core's
//! `tests/common` includes this file): a folder of ../shared/data beside the repository, or of
//! $WINGFIT_DATA. Missing, it fails the test under CI=true and is skipped with a notice elsewhere.

use std::path::{Path, PathBuf};

/// The folder `name` of the real data, or None (with a printed notice) when it is missing.
pub fn data(name: &str) -> Option<PathBuf> {
    let root = std::env::var_os("WINGFIT_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            // The workspace's folder, whichever of its crates the test is in.
            let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
            let workspace = crate_dir
                .ancestors()
                .find(|d| d.join("Cargo.lock").is_file())
                .unwrap_or(crate_dir);
            workspace.join("../shared/data")
        });
    let dir = root.join(name);
    if dir.is_dir() {
        return Some(dir);
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("real data {} is missing (set WINGFIT_DATA)", dir.display());
    }
    eprintln!(
        "NOTICE: skipping, real data {} is missing (set WINGFIT_DATA)",
        dir.display()
    );
    None
}
