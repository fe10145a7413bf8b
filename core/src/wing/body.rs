//! The body frame: the direction of travel from a linear fit of a body or shoulder marker, flight
//! speed and descent angle, and trajectories re-expressed relative to the moving reference (the
//! study's "frozen" view). Body axes: forward (horizontal component of travel), left, up.

use serde::Serialize;

use crate::V3;
use crate::error::{Error, Result};
use crate::wing::markers::Markers;

#[derive(Debug, Clone, Serialize)]
pub struct BodyFrame {
    /// The landmark whose linear path defines the frame.
    pub reference: &'static str,
    /// Reference position at frame 0 on the fitted line, metres.
    pub origin: [f64; 3],
    /// Velocity along the fitted line, m/s.
    pub velocity: [f64; 3],
    pub up: [f64; 3],
    pub forward: [f64; 3],
    pub left: [f64; 3],
    pub speed_m_s: f64,
    /// Positive when the bird descends.
    pub descent_deg: f64,
    /// RMS distance of the reference marker from its fitted line, metres: how straight the flight was.
    pub line_rms_m: f64,
    fps: f64,
}

impl BodyFrame {
    /// Fits the line to the shoulder marker (the study's choice), or else the hip.
    pub fn fit(markers: &Markers, up: V3, fps: f64) -> Result<BodyFrame> {
        let reference = ["shoulder", "hip"]
            .into_iter()
            .find(|l| markers.count(l) >= 10)
            .ok_or_else(|| {
                Error::invalid(
                    "the direction of travel needs a shoulder or hip marker present in at least 10 frames",
                )
            })?;
        let pts: Vec<(f64, V3)> = (0..markers.n_frames)
            .filter_map(|f| markers.get(reference, f).map(|p| (f as f64 / fps, p)))
            .collect();
        let n = pts.len() as f64;
        let tm = pts.iter().map(|p| p.0).sum::<f64>() / n;
        let pm = pts.iter().map(|p| p.1).sum::<V3>() / n;
        let stt: f64 = pts.iter().map(|p| (p.0 - tm).powi(2)).sum();
        let v: V3 = pts.iter().map(|p| (p.1 - pm) * (p.0 - tm)).sum::<V3>() / stt;
        let origin = pm - v * tm;
        let line_rms = (pts
            .iter()
            .map(|(t, p)| (p - (origin + v * *t)).norm_squared())
            .sum::<f64>()
            / n)
            .sqrt();
        let speed = v.norm();
        let horizontal = v - up * v.dot(&up);
        if horizontal.norm() < 1e-6 * speed.max(1e-12) || speed < 1e-6 {
            return Err(Error::invalid(
                "the reference marker does not travel horizontally; no direction of travel",
            ));
        }
        let forward = horizontal.normalize();
        let left = up.cross(&forward);
        Ok(BodyFrame {
            reference,
            origin: origin.into(),
            velocity: v.into(),
            up: up.into(),
            forward: forward.into(),
            left: left.into(),
            speed_m_s: speed,
            descent_deg: (-v.dot(&up) / speed).asin().to_degrees(),
            line_rms_m: line_rms,
            fps,
        })
    }

    /// A frame from a known straight flight path (for synthetic ground truth).
    pub fn from_line(
        reference: &'static str,
        origin: V3,
        velocity: V3,
        up: V3,
        fps: f64,
    ) -> BodyFrame {
        let speed = velocity.norm();
        let forward = (velocity - up * velocity.dot(&up)).normalize();
        BodyFrame {
            reference,
            origin: origin.into(),
            velocity: velocity.into(),
            up: up.into(),
            forward: forward.into(),
            left: up.cross(&forward).into(),
            speed_m_s: speed,
            descent_deg: (-velocity.dot(&up) / speed).asin().to_degrees(),
            line_rms_m: 0.0,
            fps,
        }
    }

    /// A frame whose axes are given (a wind tunnel, hovering): `forward` is made horizontal, the
    /// reference stays at `origin`, and nothing travels.
    pub fn fixed(reference: &'static str, origin: V3, forward: V3, up: V3, fps: f64) -> BodyFrame {
        let forward = (forward - up * forward.dot(&up)).normalize();
        BodyFrame {
            reference,
            origin: origin.into(),
            velocity: [0.0; 3],
            up: up.into(),
            forward: forward.into(),
            left: up.cross(&forward).into(),
            speed_m_s: 0.0,
            descent_deg: 0.0,
            line_rms_m: 0.0,
            fps,
        }
    }

    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// The reference's fitted position in a frame.
    pub fn reference_at(&self, frame: usize) -> V3 {
        V3::from(self.origin) + V3::from(self.velocity) * (frame as f64 / self.fps)
    }

    /// World vector -> (forward, left, up) components.
    pub fn to_body(&self, v: &V3) -> V3 {
        V3::new(
            v.dot(&V3::from(self.forward)),
            v.dot(&V3::from(self.left)),
            v.dot(&V3::from(self.up)),
        )
    }

    /// (forward, left, up) components -> world vector.
    pub fn from_body(&self, b: &V3) -> V3 {
        V3::from(self.forward) * b.x + V3::from(self.left) * b.y + V3::from(self.up) * b.z
    }

    /// A position relative to the moving reference, in body axes: the frozen view.
    pub fn frozen(&self, p: &V3, frame: usize) -> V3 {
        self.to_body(&(p - self.reference_at(frame)))
    }
}
