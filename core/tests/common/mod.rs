//! Helpers core's tests share: where real data is found, the same finder as the binary's tests.

#[path = "../../../tests/common/data.rs"]
mod data_dir;

pub use data_dir::data;
