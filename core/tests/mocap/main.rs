//! The motion-capture text formats (`formats::mocap`: TRC, DeepLabCut CSV, named-column CSV):
//! every real TRC file in ../shared/data/trc read and round-tripped, and no mutation of a valid
//! file makes a reader panic.

mod fuzz;
mod real_trc;

use std::path::PathBuf;

/// ../shared/data/trc (or $WINGFIT_DATA/trc). Missing: a failure under CI=true, else a notice.
fn trc_dir() -> Option<PathBuf> {
    let root = std::env::var_os("WINGFIT_DATA").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"),
        PathBuf::from,
    );
    let dir = root.join("trc");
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
