//! C3D files as wingfit's 3D tracks: the codec (`file`: header, parameters, processors, point
//! data, events) and the step between it and the capture model, which this module owns: a C3D
//! read as 3D points in the session's unit, with its residuals and camera masks kept as
//! provenance, and wingfit's measured and fitted markers written as a C3D. It knows nothing of
//! wings or sessions; the pipeline decides what a file is for.

mod file;

use std::path::Path;

pub use file::{C3d, C3dError, Event, PROVENANCE, Processor, Sample, read, write};

use crate::capture::{LengthUnit, Provenance, Sample3, Tracks3d};
use crate::error::{Error, Result};

/// Whether `bytes` begin as a C3D file does: byte 2 of the header is 0x50 (the parameter block's
/// key) and byte 1 the parameter block's number.
pub fn is_c3d(bytes: &[u8]) -> bool {
    bytes.len() >= 512 && bytes[1] == 0x50 && (1..=127).contains(&bytes[0])
}

/// The C3D file `bytes` (read from `path`, named in errors) as 3D tracks in the file's unit, one
/// point per label in file order. A sample the file marks missing (residual below 0) is missing; one
/// with residual 0, which C3D writers use for points they interpolated, is flagged filled;
/// the others are measured. A C3D residual is in the file's length unit, not DLTdv's pixels, so
/// it is not carried as the sample's residual (which stays NaN, as for any 3D file).
pub fn read_points(path: &Path, bytes: &[u8]) -> Result<Tracks3d> {
    let c = read(bytes).map_err(|e| Error::parse(path, None, None, e.to_string()))?;
    let unit = LengthUnit::parse(&c.units.to_ascii_lowercase()).ok_or_else(|| {
        Error::parse(
            path,
            None,
            Some("POINT:UNITS"),
            format!(
                "`{}` is not a length unit wingfit knows (m, cm, mm)",
                c.units
            ),
        )
    })?;
    let names: Vec<String> = (0..c.labels.len())
        .map(|p| match c.labels[p].as_str() {
            "" => format!("point{}", p + 1),
            l => l.to_owned(),
        })
        .collect();
    let mut t = Tracks3d::new(names, c.frames.len());
    t.units = unit;
    t.fps = Some(c.rate_hz);
    for (f, row) in c.frames.iter().enumerate() {
        for (p, s) in row.iter().enumerate().take(c.labels.len()) {
            let Some(s) = s else { continue };
            t.set(
                p,
                f,
                Sample3 {
                    xyz: s.xyz,
                    provenance: if s.residual == 0.0 {
                        Provenance::Filled
                    } else {
                        Provenance::Measured
                    },
                    cameras: u64::from(s.camera_mask),
                    residual: f64::NAN,
                },
            );
        }
    }
    Ok(t)
}

/// `t` as a C3D trial in `t.units`, at `t.fps` (1 Hz when the tracks carry none), frames from 1.
/// Provenance goes where C3D keeps it (see `PROVENANCE`): missing samples have residual -1,
/// filled ones residual 0, measured and smoothed ones a positive residual (wingfit's residuals
/// are pixels, not lengths, so the value is the smallest C3D can store, not a measurement).
pub fn c3d_of(t: &Tracks3d) -> C3d {
    let frames = (0..t.n_frames)
        .map(|f| {
            (0..t.n_points())
                .map(|p| {
                    let s = t.get(p, f);
                    let residual = match s.provenance {
                        Provenance::Missing => return None,
                        Provenance::Filled => 0.0,
                        _ => f64::NAN,
                    };
                    Some(Sample {
                        xyz: s.xyz,
                        residual,
                        camera_mask: (s.cameras & 0x7f) as u8,
                    })
                })
                .collect()
        })
        .collect();
    C3d {
        labels: t.point_names.clone(),
        descriptions: vec![String::new(); t.n_points()],
        rate_hz: t.fps.unwrap_or(1.0),
        first_frame: 1,
        units: t.units.as_str().to_owned(),
        frames,
        events: Vec::new(),
        processor: Processor::Intel,
        float_data: true,
    }
}
