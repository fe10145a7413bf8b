//! The C3D sample files (../shared/data/c3d, found as core's tests find real data), read.
#![allow(dead_code)]

use std::path::PathBuf;

pub struct Data(PathBuf);

impl Data {
    pub fn find() -> Option<Data> {
        super::data::data("c3d").map(Data)
    }

    pub fn bytes(&self, name: &str) -> Vec<u8> {
        std::fs::read(self.0.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
    }

    pub fn read(&self, name: &str) -> wingfit_core::formats::c3d::C3d {
        wingfit_core::formats::c3d::read(&self.bytes(name))
            .unwrap_or_else(|e| panic!("{name}: {e}"))
    }
}
