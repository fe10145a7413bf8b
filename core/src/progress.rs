//! Progress reporting for long computations. The library only counts work; the binary decides how
//! to show it (a terminal bar, JSON lines for the Blender add-on, or nothing).
//! It owns the `Progress` trait and `Silent`, and imports nothing, so that any computation can
//! report its work without knowing how it is shown.

/// Receives the progress of one task at a time; every method does nothing by default. It is
/// `Sync` because parallel loops call `advance` from several threads at once.
pub trait Progress: Sync {
    /// A task begins: `label` says what it is (`reconstructing`, `filling gaps`, ...) and `total`
    /// how many units of work it has; its count starts at 0.
    fn start(&self, _label: &str, _total: u64) {}
    /// `n` more units of the current task are done (in any order, from any thread).
    fn advance(&self, _n: u64) {}
    /// The current task is done, whatever the count reached.
    fn finish(&self) {}
}

/// Reports nothing.
pub struct Silent;

impl Progress for Silent {}
