//! wingfit's provenance files, written beside every xyzpts (and filled xypts) it makes, because the
//! DLTdv formats have no place for it. One row per frame, like DLTdv's files:
//! - 3D: `<point>_provenance,<point>_cameras` per point; provenance is measured, smoothed, filled or
//!   missing (a 3D sample is as good as its worst 2D input), cameras lists the 1-based cameras used
//!   joined by `+`.
//! - 2D: `<point>_cam<k>` per point and camera, with the same words.
//!
//! It owns these layouts and only writes them, into a caller's `Write` (the binary makes the
//! files); the provenance words themselves are `capture::tracks`'.

use std::io::Write;

use crate::capture::tracks::{Tracks2d, Tracks3d};

/// Writes the 3D provenance file of `t`: per point its provenance and the cameras used.
pub fn write_3d(w: &mut impl Write, t: &Tracks3d) -> std::io::Result<()> {
    let h: Vec<String> = t
        .point_names
        .iter()
        .flat_map(|n| [format!("{n}_provenance"), format!("{n}_cameras")])
        .collect();
    writeln!(w, "{}", h.join(","))?;
    for f in 0..t.n_frames {
        let row: Vec<String> = (0..t.n_points())
            .flat_map(|p| {
                let s = t.get(p, f);
                let cams: Vec<String> = (0..64)
                    .filter(|c| s.cameras & (1u64 << c) != 0)
                    .map(|c| (c + 1).to_string())
                    .collect();
                [s.provenance.as_str().to_owned(), cams.join("+")]
            })
            .collect();
        writeln!(w, "{}", row.join(","))?;
    }
    Ok(())
}

/// Writes the 2D provenance file of `t`: per point and camera its provenance.
pub fn write_2d(w: &mut impl Write, t: &Tracks2d) -> std::io::Result<()> {
    let h: Vec<String> = t
        .point_names
        .iter()
        .flat_map(|n| (1..=t.n_cameras).map(move |c| format!("{n}_cam{c}")))
        .collect();
    writeln!(w, "{}", h.join(","))?;
    for f in 0..t.n_frames {
        let row: Vec<&str> = (0..t.n_points())
            .flat_map(|p| (0..t.n_cameras).map(move |c| (p, c)))
            .map(|(p, c)| t.provenance(p, c, f).as_str())
            .collect();
        writeln!(w, "{}", row.join(","))?;
    }
    Ok(())
}
