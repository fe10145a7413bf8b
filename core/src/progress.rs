//! Progress reporting for long computations. The library only counts work; the binary decides how
//! to show it (a terminal bar, JSON lines for the Blender add-on, or nothing).

pub trait Progress: Sync {
    fn start(&self, _label: &str, _total: u64) {}
    fn advance(&self, _n: u64) {}
    fn finish(&self) {}
}

/// Reports nothing.
pub struct Silent;

impl Progress for Silent {}
