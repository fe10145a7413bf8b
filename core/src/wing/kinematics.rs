//! Joint kinematics from fitted poses, and wingbeat timing.
//! - humerus elevation: the humerus's angle above the horizontal plane (negative = depressed);
//! - humerus protraction: in the horizontal plane, the humerus's angle forward of the lateral axis
//!   (negative = retracted);
//! - elbow and wrist: the included angles shoulder-elbow-wrist and elbow-wrist-manus tip
//!   (180 = straight; smaller = flexed).
//!
//! Wingbeats: a downstroke is the wrist moving down relative to the moving body reference; a
//! cycle runs from one top of the wrist path to the next.
//!
//! It owns these definitions and works on fitted poses alone: it imports none of `markers`, `lsq`
//! and `fit`.

use serde::Serialize;

use crate::V3;
use crate::wing::body::BodyFrame;
use crate::wing::pose::Pose;
use crate::wing::rig::Side;

/// One frame's joint angles, degrees, as defined in the module docs.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Angles {
    /// Humerus above the body's horizontal plane; negative when depressed.
    pub elevation_deg: f64,
    /// Humerus forward of the lateral axis, in the horizontal plane; negative when retracted.
    pub protraction_deg: f64,
    /// Shoulder-elbow-wrist included angle: 180 straight.
    pub elbow_deg: f64,
    /// Elbow-wrist-manus tip included angle: 180 straight (the fit sets NaN where no marker
    /// placed the hand).
    pub wrist_deg: f64,
}

fn included(a: V3, b: V3) -> f64 {
    a.normalize()
        .dot(&b.normalize())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// The joint angles of a pose, degrees. The humerus angles are taken in the body axes, towards
/// the wing's own side, so a left and a right wing read alike.
pub fn angles(pose: &Pose, body: &BodyFrame, side: Side) -> Angles {
    let h = body.to_body(&(pose.elbow - pose.shoulder));
    let lateral = side.lateral_sign() * h.y;
    Angles {
        elevation_deg: (h.z / h.norm()).clamp(-1.0, 1.0).asin().to_degrees(),
        protraction_deg: h.x.atan2(lateral).to_degrees(),
        elbow_deg: included(pose.shoulder - pose.elbow, pose.wrist - pose.elbow),
        wrist_deg: included(pose.elbow - pose.wrist, pose.manus_tip - pose.wrist),
    }
}

/// One wingbeat cycle, top of the wrist path to the next top. Frames are indices from 0.
#[derive(Debug, Clone, Serialize)]
pub struct Wingbeat {
    /// 1 for the first complete cycle of the take.
    pub cycle: usize,
    /// Top of the wrist path: the downstroke starts.
    pub start_frame: usize,
    /// Bottom: the upstroke starts.
    pub bottom_frame: usize,
    /// The next top.
    pub end_frame: usize,
    /// Start to end, seconds.
    pub period_s: f64,
    /// Start to bottom, seconds.
    pub downstroke_s: f64,
    /// `downstroke_s / period_s`.
    pub downstroke_fraction: f64,
    /// `1 / period_s`, Hz.
    pub frequency_hz: f64,
}

/// The take's wingbeats: the complete cycles and their averages.
#[derive(Debug, Clone, Serialize)]
pub struct WingbeatSummary {
    /// Complete cycles in time order; empty when the take holds less than one.
    pub cycles: Vec<Wingbeat>,
    /// Cycles over their total duration, Hz; without a complete cycle, from the half beats
    /// between a top and a bottom; None when there is not even one of those.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frequency_hz: Option<f64>,
    /// The cycles' mean downstroke fraction; None without a complete cycle.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub downstroke_fraction: Option<f64>,
}

/// Tops and bottoms of a height signal, each at least `threshold` from the last extreme of the
/// other kind: noise far below a wingbeat's amplitude cannot make a beat.
fn extremes(h: &[Option<f64>], threshold: f64) -> Vec<(usize, bool)> {
    let mut out: Vec<(usize, bool)> = Vec::new();
    let mut cand: Option<(usize, f64)> = None; // running extreme of the current direction
    let mut rising: Option<bool> = None;
    for (f, v) in h.iter().enumerate() {
        let Some(v) = *v else { continue };
        let Some((cf, cv)) = cand else {
            cand = Some((f, v));
            continue;
        };
        match rising {
            None => {
                if v - cv > threshold {
                    rising = Some(true);
                    cand = Some((f, v));
                } else if cv - v > threshold {
                    rising = Some(false);
                    cand = Some((f, v));
                }
            }
            Some(true) => {
                if v > cv {
                    cand = Some((f, v));
                } else if cv - v > threshold {
                    out.push((cf, true));
                    rising = Some(false);
                    cand = Some((f, v));
                }
            }
            Some(false) => {
                if v < cv {
                    cand = Some((f, v));
                } else if v - cv > threshold {
                    out.push((cf, false));
                    rising = Some(true);
                    cand = Some((f, v));
                }
            }
        }
    }
    out
}

/// Wingbeats from the wrist's height relative to the body reference (metres, per frame, None
/// where unseen) at `fps` frames per second. A top or bottom counts only when the height has
/// turned by a quarter of its whole range since the last extreme, so noise makes no beats.
pub fn wingbeats(wrist_height: &[Option<f64>], fps: f64) -> WingbeatSummary {
    let vals: Vec<f64> = wrist_height.iter().flatten().copied().collect();
    let range = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - vals.iter().cloned().fold(f64::INFINITY, f64::min);
    let ex = if range.is_finite() {
        extremes(wrist_height, 0.25 * range)
    } else {
        vec![]
    };
    let mut cycles = Vec::new();
    for w in ex.windows(3) {
        if let [(a, true), (b, false), (c, true)] = *w {
            let period = (c - a) as f64 / fps;
            let down = (b - a) as f64 / fps;
            cycles.push(Wingbeat {
                cycle: cycles.len() + 1,
                start_frame: a,
                bottom_frame: b,
                end_frame: c,
                period_s: period,
                downstroke_s: down,
                downstroke_fraction: down / period,
                frequency_hz: 1.0 / period,
            });
        }
    }
    let n = cycles.len() as f64;
    let (frequency_hz, downstroke_fraction) = if cycles.is_empty() {
        // Less than a full cycle: a half beat between a top and a bottom still gives a rate.
        let half = ex
            .windows(2)
            .map(|w| (w[1].0 - w[0].0) as f64 / fps)
            .collect::<Vec<_>>();
        let f =
            (!half.is_empty()).then(|| 1.0 / (2.0 * half.iter().sum::<f64>() / half.len() as f64));
        (f, None)
    } else {
        (
            Some(n / cycles.iter().map(|c| c.period_s).sum::<f64>()),
            Some(cycles.iter().map(|c| c.downstroke_fraction).sum::<f64>() / n),
        )
    };
    WingbeatSummary {
        cycles,
        frequency_hz,
        downstroke_fraction,
    }
}
