//! Where the C3D sample files are, as wingfit's tests find real data: `$WINGFIT_DATA/c3d`, else
//! `shared/data/c3d` beside the repository. Missing data fails under CI=true and is skipped, with
//! a notice, elsewhere.
#![allow(dead_code)]

use std::path::PathBuf;

pub struct Data(PathBuf);

impl Data {
    pub fn find() -> Option<Data> {
        let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let roots = match std::env::var_os("WINGFIT_DATA") {
            Some(root) => vec![PathBuf::from(root)],
            None => vec![
                manifest.join("../shared/data"),
                manifest.join("../../shared/data"),
            ],
        };
        if let Some(dir) = roots.iter().map(|r| r.join("c3d")).find(|d| d.is_dir()) {
            return Some(Data(dir));
        }
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("real data {:?}/c3d is missing (set WINGFIT_DATA)", roots[0]);
        }
        eprintln!(
            "NOTICE: skipping, real data {:?}/c3d is missing (set WINGFIT_DATA)",
            roots[0]
        );
        None
    }

    pub fn bytes(&self, name: &str) -> Vec<u8> {
        std::fs::read(self.0.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
    }

    pub fn read(&self, name: &str) -> wingfit_core::formats::c3d::C3d {
        wingfit_core::formats::c3d::read(&self.bytes(name))
            .unwrap_or_else(|e| panic!("{name}: {e}"))
    }
}
