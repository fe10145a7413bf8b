//! The C3D codec (`formats::c3d`) on the c3d.org and BTK sample files in ../shared/data/c3d:
//! what each must give, how damaged ones are refused, what it writes and reads back, and that no
//! mutation of a sample file makes it panic. The comparison with the Python references (ezc3d and
//! the `c3d` package) is tests/python/test_c3d.py.

mod common;
#[path = "../common/mod.rs"]
mod data;
mod fuzz;
mod read;
mod write;
