//! Argus Clicker `*-xypts.csv`: columns `{track}_cam_{n}_x` and `_y`, sorted as text (so `cam_10`
//! comes before `cam_2`), image origin bottom-left. Parsed by name; returned in camera order.
//! Argus's own xyzpts are not read: its reconstruction mixes up the v rows between cameras, so
//! wingfit reconstructs from these 2D points and the coefficients instead.
//! It owns the Argus column names only: the numbers are parsed by `table` and the tracks built by
//! `dltdv`, and it writes nothing.

use std::path::Path;

use super::{dltdv, table};
use crate::capture::camera::Origin;
use crate::capture::tracks::Tracks2d;
use crate::error::{Error, Result};

/// The image origin of Argus Clicker's coordinates.
pub const ORIGIN: Origin = Origin::BottomLeft;

/// Reads an Argus Clicker xypts file: 2D tracks in pixels, as written (bottom-left origin, see
/// `ORIGIN`), cameras in number order, row k as frame k.
pub fn read_xypts(path: &Path) -> Result<Tracks2d> {
    xypts_from_table(path, &table::read(path, true)?)
}

/// 2D tracks from an already-read Argus xypts table.
pub(crate) fn xypts_from_table(path: &Path, t: &table::Table) -> Result<Tracks2d> {
    let mut names = dltdv::Names::default();
    let mut cols = Vec::with_capacity(t.header.len());
    for h in &t.header {
        let (name, cam, axis) = dltdv::split_camera_column(h, "_cam_").ok_or_else(|| {
            Error::parse(
                path,
                Some(1),
                Some(h),
                "expected an Argus column such as track1_cam_1_x",
            )
        })?;
        cols.push((names.id(name), cam, axis));
    }
    dltdv::tracks_from_columns(path, t, names.names, &cols)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_sorted_cameras_come_back_in_order() {
        let mut header = Vec::new();
        let mut cams: Vec<usize> = (1..=10).collect();
        cams.sort_by_key(|c| c.to_string());
        for c in &cams {
            header.push(format!("wing_cam_{c}_x"));
            header.push(format!("wing_cam_{c}_y"));
        }
        let row: Vec<String> = cams
            .iter()
            .flat_map(|c| [format!("{}", c * 10), format!("{}", c * 10 + 1)])
            .collect();
        let text = format!("{}\n{}\n", header.join(","), row.join(","));
        let path = std::env::temp_dir().join(format!("wingfit-argus-{}.csv", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let t = read_xypts(&path).unwrap();
        std::fs::remove_file(&path).ok();
        assert_eq!(t.n_cameras, 10);
        for c in 0..10 {
            let want = ((c + 1) * 10) as f64;
            assert_eq!(t.get(0, c, 0), Some([want, want + 1.0]));
        }
    }
}
