//! Argus Clicker `*-xypts.csv`: columns `{track}_cam_{n}_x` and `_y`, sorted as text (so `cam_10`
//! comes before `cam_2`), image origin bottom-left. Parsed by name; returned in camera order.
//! Argus's own xyzpts are not read: its reconstruction mixes up the v rows between cameras, so
//! wingfit reconstructs from these 2D points and the coefficients instead.

use std::path::Path;

use super::table;
use crate::camera::Origin;
use crate::error::{Error, Result};
use crate::tracks::Tracks2d;

/// The image origin of Argus Clicker's coordinates.
pub const ORIGIN: Origin = Origin::BottomLeft;

fn split_column(col: &str) -> Option<(&str, usize, usize)> {
    let at = col.rfind("_cam_")?;
    let (name, rest) = (&col[..at], &col[at + 5..]);
    let (cam, axis) = rest.split_once('_')?;
    let cam: usize = cam.parse().ok()?;
    let axis = match axis {
        "x" | "X" => 0,
        "y" | "Y" => 1,
        _ => return None,
    };
    (cam >= 1 && !name.is_empty()).then_some((name, cam - 1, axis))
}

pub fn read_xypts(path: &Path) -> Result<Tracks2d> {
    let t = table::read(path, true)?;
    let mut names: Vec<String> = Vec::new();
    let mut cols = Vec::with_capacity(t.header.len());
    for h in &t.header {
        let (name, cam, axis) = split_column(h).ok_or_else(|| {
            Error::parse(
                path,
                Some(1),
                Some(h),
                "expected an Argus column such as track1_cam_1_x",
            )
        })?;
        let p = names.iter().position(|n| n == name).unwrap_or_else(|| {
            names.push(name.to_owned());
            names.len() - 1
        });
        cols.push((p, cam, axis));
    }
    super::dltdv::tracks_from_columns(path, &t, names, &cols, |uv| uv)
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
