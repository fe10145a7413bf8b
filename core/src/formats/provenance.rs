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

use super::number::write_rows;
use crate::capture::tracks::{Tracks2d, Tracks3d};

/// Writes the 3D provenance file of `t`: per point its provenance and the cameras used.
pub fn write_3d(w: &mut (impl Write + Send), t: &Tracks3d) -> std::io::Result<()> {
    let h: Vec<String> = t
        .point_names
        .iter()
        .flat_map(|n| [format!("{n}_provenance"), format!("{n}_cameras")])
        .collect();
    writeln!(w, "{}", h.join(","))?;
    // The lists of the first eight cameras' masks, made once: most captures have two to four
    // cameras, and a sample's list is then a copy rather than a loop over its bits.
    let lists: Vec<Vec<u8>> = (0..256u64)
        .map(|m| {
            let mut l = Vec::new();
            push_cameras(&mut l, m);
            l
        })
        .collect();
    write_rows(w, t.n_frames, |f, out| {
        for p in 0..t.n_points() {
            let s = t.get(p, f);
            if p > 0 {
                out.push(b',');
            }
            out.extend_from_slice(s.provenance.as_str().as_bytes());
            out.push(b',');
            match usize::try_from(s.cameras).ok().and_then(|m| lists.get(m)) {
                Some(l) => out.extend_from_slice(l),
                None => push_cameras(out, s.cameras),
            }
        }
        out.push(b'\n');
    })
}

/// Appends the 1-based numbers of the cameras in `mask`, joined by `+`.
fn push_cameras(out: &mut Vec<u8>, mask: u64) {
    // The set bits, lowest first, rather than a test of all 64.
    let mut cams = mask;
    while cams != 0 {
        let c = cams.trailing_zeros() + 1;
        out.extend_from_slice(itoa::Buffer::new().format(c).as_bytes());
        cams &= cams - 1;
        if cams != 0 {
            out.push(b'+');
        }
    }
}

/// Writes the 2D provenance file of `t`: per point and camera its provenance.
pub fn write_2d(w: &mut (impl Write + Send), t: &Tracks2d) -> std::io::Result<()> {
    let h: Vec<String> = t
        .point_names
        .iter()
        .flat_map(|n| (1..=t.n_cameras).map(move |c| format!("{n}_cam{c}")))
        .collect();
    writeln!(w, "{}", h.join(","))?;
    write_rows(w, t.n_frames, |f, out| {
        for p in 0..t.n_points() {
            for c in 0..t.n_cameras {
                if p + c > 0 {
                    out.push(b',');
                }
                out.extend_from_slice(t.provenance(p, c, f).as_str().as_bytes());
            }
        }
        out.push(b'\n');
    })
}
