//! Where core's tests find real data: a folder of ../shared/data beside the repository (or of
//! $WINGFIT_DATA). Missing, it fails the test under CI=true and is skipped with a notice elsewhere.

use std::path::PathBuf;

/// The folder `name` of the real data, or None (with a printed notice) when it is missing.
pub fn data(name: &str) -> Option<PathBuf> {
    let root = std::env::var_os("WINGFIT_DATA").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"),
        PathBuf::from,
    );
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
