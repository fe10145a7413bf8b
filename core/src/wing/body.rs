//! The body frame: forward from the session's `[body] forward` or else from the direction of
//! travel (a linear fit of the shoulder or hip marker), or for a bird that does not travel from
//! its hip and shoulder markers or its arm (`facing`); flight speed and descent angle when the
//! bird travels, and trajectories re-expressed relative to the moving reference (the study's
//! "frozen" view). Body axes: forward (horizontal), left, up.
//! It owns the body axes and the frozen view; it reads `markers`, the landmark names and
//! `facing`, and imports neither a solver nor `fit`.

use serde::Serialize;

use crate::V3;
use crate::error::{Error, Result};
use crate::wing::facing::Facing;
use crate::wing::landmark::{HIP, SHOULDER};
use crate::wing::markers::Markers;

/// The bird's body axes and its moving reference point over the take, in the calibration frame
/// (metres, seconds). Axes are unit vectors in calibration axes. Build it with `fit`,
/// `from_line` or `fixed`.
#[derive(Debug, Clone, Serialize)]
pub struct BodyFrame {
    /// The landmark whose linear path defines the frame.
    pub reference: &'static str,
    /// Reference position at frame 0 on the fitted line, metres.
    pub origin: [f64; 3],
    /// Velocity along the fitted line, m/s.
    pub velocity: [f64; 3],
    /// The calibration frame's up axis.
    pub up: [f64; 3],
    /// The bird's forward axis, horizontal (perpendicular to `up`).
    pub forward: [f64; 3],
    /// The bird's left: `up` x `forward`.
    pub left: [f64; 3],
    /// Where `forward` comes from: `session` (`[body] forward`), `travel` (the direction of
    /// travel), or for a bird that does not travel `hip and shoulder markers` or `arm` (`facing`).
    pub forward_source: &'static str,
    /// Which way the arm's markers say the bird faces (`facing`), trusted or not, when enough
    /// frames hold the arm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub facing: Option<Facing>,
    /// Whether the reference travels at least `travel_threshold_m_s`: flight speed and descent are
    /// reported only then (a bird in a wind tunnel or hovering does not travel).
    pub travels: bool,
    /// The speed below which the reference does not travel, m/s (0 for `from_line` and `fixed`).
    pub travel_threshold_m_s: f64,
    /// The reference's speed along its fitted line, m/s, when it travels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed_m_s: Option<f64>,
    /// Positive when the bird descends; when it travels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub descent_deg: Option<f64>,
    /// RMS distance of the reference marker from its fitted line, metres: how straight the flight was.
    pub line_rms_m: f64,
    /// How the moving reference is placed in each frame: `line` (the fitted straight path, for a
    /// travelling bird) or `smoothed` (the reference marker averaged over one wingbeat, for a bird
    /// that holds station and drifts, as in a wind tunnel).
    pub reference_path: &'static str,
    /// The averaging window of a `smoothed` path, frames.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub smoothing_frames: Option<usize>,
    #[serde(skip)]
    track: Option<Vec<V3>>,
    fps: f64,
}

/// The median horizontal hip-to-shoulder direction over the frames that see both, when there are
/// enough of them, the two are at least `MIN_HIP_SHOULDER_M` apart horizontally, and the direction
/// holds (its frames agree within `MAX_HIP_SHOULDER_SPREAD_DEG`).
fn hip_to_shoulder(markers: &Markers, up: V3) -> Option<V3> {
    let dirs: Vec<V3> = (0..markers.n_frames)
        .filter_map(|f| {
            let d = markers.get(SHOULDER, f)? - markers.get(HIP, f)?;
            let h = d - up * d.dot(&up);
            (h.norm() >= MIN_HIP_SHOULDER_M).then(|| h.normalize())
        })
        .collect();
    if dirs.len() < crate::wing::MIN_FRAMES {
        return None;
    }
    let mean = dirs.iter().sum::<V3>();
    if mean.norm() < 1e-9 {
        return None;
    }
    let mean = mean.normalize();
    let mut off: Vec<f64> = dirs
        .iter()
        .map(|d| d.dot(&mean).clamp(-1.0, 1.0).acos().to_degrees())
        .collect();
    off.sort_by(f64::total_cmp);
    (off[off.len() / 2] <= MAX_HIP_SHOULDER_SPREAD_DEG).then_some(mean)
}

/// Closer than this horizontally, hip and shoulder markers do not give a direction.
const MIN_HIP_SHOULDER_M: f64 = 0.01;
/// The median angle of a frame's hip-to-shoulder direction from their mean, beyond which the
/// direction is too unsteady to be the body's axis.
const MAX_HIP_SHOULDER_SPREAD_DEG: f64 = 20.0;

impl BodyFrame {
    /// Fits the line to the shoulder marker (the study's choice), or else the hip. `forward`, when
    /// given (the session's `[body] forward`), replaces the direction of travel. A reference slower
    /// than `travel_threshold_m_s` does not travel: without `forward` its direction is noise, so the
    /// hip-to-shoulder direction is used when both markers are there, else the way the arm says
    /// the bird faces (`facing`) when that reading is trusted; the returned warning names the
    /// session key that fixes it.
    pub fn fit(
        markers: &Markers,
        up: V3,
        fps: f64,
        forward: Option<V3>,
        travel_threshold_m_s: f64,
    ) -> Result<(BodyFrame, Option<String>)> {
        let reference = [SHOULDER, HIP]
            .into_iter()
            .find(|l| markers.count(l) >= crate::wing::MIN_FRAMES)
            .ok_or_else(|| {
                Error::invalid(format!(
                    "the body frame needs a shoulder or hip marker present in at least {} frames",
                    crate::wing::MIN_FRAMES
                ))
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
        let travels = speed >= travel_threshold_m_s;
        let horizontal = v - up * v.dot(&up);
        let mut warning = None;
        let facing = Facing::read(markers, up);
        let along_body = (!travels && forward.is_none())
            .then(|| hip_to_shoulder(markers, up))
            .flatten();
        let (forward, source) = match (forward, along_body) {
            (Some(f), _) => (f - up * f.dot(&up), "session"),
            (None, Some(f)) => {
                warning = Some(format!(
                    "the {reference} marker travels {speed:.2} m/s, under {travel_threshold_m_s:.2} m/s: the body's forward axis comes from the hip-to-shoulder direction, which leans toward the fitted wing's side by the shoulder's offset from the midline (set [body] forward in the session for an exact axis)"
                ));
                (f, "hip and shoulder markers")
            }
            (None, None) => {
                let slow = format!(
                    "the {reference} marker travels {speed:.2} m/s, under {travel_threshold_m_s:.2} m/s (about a body length a second): its direction of travel is noise"
                );
                match facing.as_ref().filter(|f| f.trusted) {
                    Some(f) if !travels => {
                        warning = Some(format!("{slow}; {}", f.taken()));
                        (V3::from(f.forward), "arm")
                    }
                    _ => {
                        if !travels {
                            warning = Some(format!(
                                "{slow}, so the body axes are too, and the arm's markers do not say which way the bird faces. Set the bird's forward axis in the session: [body] forward = \"+x\" (or -x, +y, -y, +z, -z, or [x, y, z])"
                            ));
                        }
                        (horizontal, "travel")
                    }
                }
            }
        };
        if forward.norm() < 1e-9 {
            return Err(Error::invalid(
                "no horizontal forward direction: the reference does not travel horizontally (set [body] forward in the session)",
            ));
        }
        let forward = forward.normalize();
        let left = up.cross(&forward);
        Ok((
            BodyFrame {
                reference,
                origin: origin.into(),
                velocity: v.into(),
                up: up.into(),
                forward: forward.into(),
                left: left.into(),
                forward_source: source,
                facing,
                travels,
                travel_threshold_m_s,
                speed_m_s: travels.then_some(speed),
                descent_deg: travels.then(|| (-v.dot(&up) / speed).asin().to_degrees()),
                line_rms_m: line_rms,
                reference_path: "line",
                smoothing_frames: None,
                track: None,
                fps,
            },
            warning,
        ))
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
            forward_source: "travel",
            facing: None,
            travels: true,
            travel_threshold_m_s: 0.0,
            speed_m_s: Some(speed),
            descent_deg: Some((-velocity.dot(&up) / speed).asin().to_degrees()),
            line_rms_m: 0.0,
            reference_path: "line",
            smoothing_frames: None,
            track: None,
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
            forward_source: "session",
            facing: None,
            travels: false,
            travel_threshold_m_s: 0.0,
            speed_m_s: None,
            descent_deg: None,
            line_rms_m: 0.0,
            reference_path: "line",
            smoothing_frames: None,
            track: None,
            fps,
        }
    }

    /// The capture's frame rate, frames per second: frame `f` is at `f / fps` seconds.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// The reference's position in a frame: on the fitted line, or on the smoothed path.
    pub fn reference_at(&self, frame: usize) -> V3 {
        match &self.track {
            Some(t) if !t.is_empty() => t[frame.min(t.len() - 1)],
            _ => V3::from(self.origin) + V3::from(self.velocity) * (frame as f64 / self.fps),
        }
    }

    /// Follows the reference marker instead of a line: its position averaged over `window`
    /// frames (a wingbeat, so the skin's motion within a beat cancels and the drift stays),
    /// linearly interpolated across gaps and held past its ends. A bird that holds station in a
    /// wind tunnel drifts by more than its wing moves; a line through that drift would smear
    /// the frozen view and any centre of rotation fitted in it.
    pub fn follow(&mut self, markers: &Markers, window: usize) {
        let (pos, _) = markers.series(self.reference);
        let n = markers.n_frames;
        let half = window.max(1) / 2;
        let avg: Vec<Option<V3>> = (0..n)
            .map(|f| {
                let (lo, hi) = (f.saturating_sub(half), (f + half).min(n - 1));
                let v: Vec<V3> = (lo..=hi)
                    .filter_map(|k| pos.get(k).copied().flatten())
                    .collect();
                // At least half the window seen, so one sample cannot stand for a beat.
                (v.len() * 2 > hi - lo).then(|| v.iter().sum::<V3>() / v.len() as f64)
            })
            .collect();
        let known: Vec<usize> = (0..n).filter(|&f| avg[f].is_some()).collect();
        if known.is_empty() {
            return;
        }
        let track = (0..n)
            .map(|f| {
                let after = known.partition_point(|&k| k < f);
                match (after.checked_sub(1).map(|i| known[i]), known.get(after)) {
                    (_, Some(&b)) if b == f => avg[f].unwrap_or_default(),
                    (Some(a), Some(&b)) => {
                        let t = (f - a) as f64 / (b - a) as f64;
                        avg[a].unwrap_or_default() * (1.0 - t) + avg[b].unwrap_or_default() * t
                    }
                    (Some(a), None) => avg[a].unwrap_or_default(),
                    (None, Some(&b)) => avg[b].unwrap_or_default(),
                    (None, None) => V3::zeros(),
                }
            })
            .collect();
        self.track = Some(track);
        self.reference_path = "smoothed";
        self.smoothing_frames = Some(2 * half + 1);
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

    /// The body in a frame: the moving reference and the body axes, for the exporters' body bone.
    pub fn pose_at(&self, frame: usize) -> BodyPose {
        BodyPose {
            origin: self.reference_at(frame),
            forward: self.forward.into(),
            left: self.left.into(),
            up: self.up.into(),
        }
    }
}

/// The body in one frame, calibration axes, metres: where its moving reference is and which way
/// its axes point. body.csv holds one per frame; the exports' body bone follows it. The axes are
/// the take's (a heading and the calibration's up) until a rig measures the body's own pitch and
/// roll, which is why they are written per frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    /// The moving reference (`BodyFrame::reference_at`).
    pub origin: V3,
    /// The bird's forward axis, unit length.
    pub forward: V3,
    /// The bird's left axis, unit length.
    pub left: V3,
    /// The bird's up axis, unit length.
    pub up: V3,
}

impl BodyPose {
    /// A point given in body axes (forward, left, up components) relative to the reference, in
    /// calibration axes.
    pub fn from_body(&self, b: &V3) -> V3 {
        self.origin + self.forward * b.x + self.left * b.y + self.up * b.z
    }

    /// A point of the calibration axes in body axes relative to the reference.
    pub fn to_body(&self, p: &V3) -> V3 {
        let d = p - self.origin;
        V3::new(d.dot(&self.forward), d.dot(&self.left), d.dot(&self.up))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::tracks::Provenance;

    /// A bird holding station, its hip 6 cm behind and 1.5 cm medial of its shoulder, both
    /// jittering by a few millimetres; forward is +y.
    fn hovering(hip: bool) -> Markers {
        let n = 200;
        let mut m = Markers::new(n);
        let jitter = |f: usize, k: f64| 0.003 * ((f as f64) * k).sin();
        let shoulder: Vec<Option<V3>> = (0..n)
            .map(|f| {
                Some(V3::new(
                    0.015 + jitter(f, 0.7),
                    jitter(f, 1.3),
                    1.0 + jitter(f, 0.4),
                ))
            })
            .collect();
        m.insert("shoulder", shoulder, vec![Provenance::Measured; n]);
        if hip {
            let h: Vec<Option<V3>> = (0..n)
                .map(|f| Some(V3::new(jitter(f, 1.1), -0.06 + jitter(f, 0.9), 0.99)))
                .collect();
            m.insert("hip", h, vec![Provenance::Measured; n]);
        }
        m
    }

    #[test]
    fn a_bird_holding_station_faces_along_its_hip_and_shoulder() {
        let up = V3::z();
        let (b, w) = BodyFrame::fit(&hovering(true), up, 250.0, None, 0.5).unwrap();
        assert!(!b.travels);
        assert_eq!(b.forward_source, "hip and shoulder markers");
        let angle = V3::from(b.forward).dot(&V3::y()).acos().to_degrees();
        // atan(1.5 / 6) = 14 degrees toward the wing's side, as the warning says.
        assert!(angle < 16.0, "{angle} degrees from +y");
        assert!(w.is_some_and(|w| w.contains("[body] forward")));
        // The session's axis wins; without a hip, the direction of travel is noise and said so.
        let (b, _) = BodyFrame::fit(&hovering(true), up, 250.0, Some(V3::y()), 0.5).unwrap();
        assert_eq!(b.forward_source, "session");
        let (b, w) = BodyFrame::fit(&hovering(false), up, 250.0, None, 0.5).unwrap();
        assert_eq!(b.forward_source, "travel");
        assert!(w.is_some_and(|w| w.contains("its direction of travel is noise")));
    }
}
