//! The motion-capture text formats (`formats::mocap`: TRC, DeepLabCut CSV, named-column CSV):
//! every real TRC file in ../shared/data/trc read and round-tripped, and no mutation of a valid
//! file makes a reader panic.

#[path = "../common/mod.rs"]
mod common;
mod fuzz;
mod real_trc;

use std::path::PathBuf;

/// ../shared/data/trc (or $WINGFIT_DATA/trc).
fn trc_dir() -> Option<PathBuf> {
    common::data("trc")
}
