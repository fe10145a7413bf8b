//! A synthetic bird that flies a rig with a parametric wingbeat, seen by the study's two cameras.
//! Defaults come from the study: 13 Hz, 52% downstroke, 4.4 m/s descending at 13 degrees, 500 fps.
//! Markers sit slightly off their landmarks (towards the ventral side), pixel noise is added, and
//! occlusion gaps fall in the upstroke, longer for proximal markers. Ground truth (joints, angles,
//! feather tips) is computed with the same definitions the fit uses, so errors can be measured.
//! It owns this generator; its truth uses the fit's own model (`pose`, `feathers`, `kinematics`)
//! but calls no solver and not `fit`, and it writes no file (`wingfit synth` does).

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::V3;
use crate::capture::camera::Camera;
use crate::capture::tracks::{Provenance, Sample3, Tracks2d, Tracks3d};
use crate::synth::{Filming, film, study_cameras};
use crate::wing::body::BodyFrame;
use crate::wing::feathers::{FeatherPlan, control_points, feather_tips, insertion};
use crate::wing::kinematics::{Angles, angles};
use crate::wing::landmark::{
    ANKLE, ELBOW, HIP, MANUS, P4_MID, P4_TIP, P9_MID, P9_TIP, S2_TIP, SHOULDER, WRIST, landmark_key,
};
use crate::wing::markers::Markers;
use crate::wing::pose::{Chain, Pose, forward};
use crate::wing::rig::{BoneName, Rig, Side};

/// What the study bird does and how it is filmed; `Default` is the study's.
#[derive(Debug, Clone, Copy)]
pub struct BirdOptions {
    /// Seeds every random draw: the same options give the same bird.
    pub seed: u64,
    /// Frames per second.
    pub fps: f64,
    /// Frames to make.
    pub n_frames: usize,
    /// Wingbeat frequency, Hz.
    pub frequency_hz: f64,
    /// Fraction of a beat spent in the downstroke, in (0, 1).
    pub downstroke_fraction: f64,
    /// Flight speed along the path, m/s.
    pub speed_m_s: f64,
    /// Descent angle of the path below the horizontal, degrees.
    pub descent_deg: f64,
    /// How the cameras digitise it: pixel noise and occlusion gaps.
    pub filming: Filming,
    /// The wing that is flown and filmed (a left wing is the rig mirrored).
    pub side: Side,
}

impl Default for BirdOptions {
    /// The study's: 13 Hz, 52% downstroke, 4.4 m/s descending at 13 degrees, 100 frames at 500
    /// fps, a right wing, `Filming::default`.
    fn default() -> Self {
        BirdOptions {
            seed: 1,
            fps: 500.0,
            n_frames: 100,
            frequency_hz: 13.0,
            downstroke_fraction: 0.52,
            speed_m_s: 4.4,
            descent_deg: 13.0,
            filming: Filming {
                clip_to_image: false,
                ..Filming::default()
            },
            side: Side::Right,
        }
    }
}

/// A synthetic bird's ground truth, one entry per frame (frame 0 first), in the calibration frame
/// in metres.
pub struct Truth {
    /// The body frame the bird was flown in.
    pub body: BodyFrame,
    /// The true joints.
    pub poses: Vec<Pose>,
    /// The true kinematic angles, degrees.
    pub angles: Vec<Angles>,
    /// The true feather tips, in rig order; NaN where the generator could not place them.
    pub feathers: Vec<Vec<V3>>,
    /// Marker positions without noise, metres.
    pub markers: Tracks3d,
}

/// A synthetic capture: cameras, what they digitised, and the truth to measure a fit against.
pub struct Bird {
    /// The study's two cameras (`study_cameras`).
    pub cameras: Vec<Camera>,
    /// The markers' 2D tracks in every camera, pixels, with noise and occlusion gaps; named by
    /// landmark.
    pub xypts: Tracks2d,
    /// The ground truth.
    pub truth: Truth,
}

/// The wingbeat phase in [0, 2 pi): the downstroke fills [0, pi).
fn phase(t: f64, o: &BirdOptions, phase0: f64) -> f64 {
    let s = (t * o.frequency_hz + phase0).rem_euclid(1.0);
    let d = o.downstroke_fraction;
    if s < d {
        PI * s / d
    } else {
        PI + PI * (s - d) / (1.0 - d)
    }
}

/// Marker landmarks of the rig, ventral ones only (a synthetic bird has no dorsal duplicates).
fn marker_landmarks(rig: &Rig) -> Vec<(&'static str, f64)> {
    rig.markers
        .iter()
        .filter_map(|m| landmark_key(&m.landmark).map(|l| (l, -m.offset.vector().z)))
        .collect()
}

/// Flies `rig` through the study's two cameras for `o.n_frames` frames: the 2D tracks (pixels,
/// top-left origin, first pixel centre at 0) and the truth (metres, in a Z-up calibration frame,
/// the bird travelling along +x and descending). The same options, seed included, give the same
/// bird.
pub fn fly(rig: &Rig, o: &BirdOptions) -> Bird {
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let phase0: f64 = rng.gen_range(0.0..1.0);
    let landmarks = marker_landmarks(rig);
    let names: Vec<String> = landmarks.iter().map(|(l, _)| l.to_string()).collect();
    let mut truth_markers = Tracks3d::new(names.clone(), o.n_frames);
    truth_markers.fps = Some(o.fps);
    let flight = Flight {
        rig,
        o,
        body: travelling_body(o),
        // The true feathers lie on the rig's own curve, as the fit lays them: this generator
        // flies the fit's model (`synth::independent` does not).
        plan: FeatherPlan::of_rig(rig),
        landmarks,
    };
    let mut poses = Vec::with_capacity(o.n_frames);
    let mut truth_angles = Vec::with_capacity(o.n_frames);
    let mut feathers = Vec::with_capacity(o.n_frames);
    let mut phases = Vec::with_capacity(o.n_frames);
    for f in 0..o.n_frames {
        let t = f as f64 / o.fps;
        let psi = phase(t, o, phase0);
        phases.push(psi);
        let (pose, a, tips) = flight.frame(f, psi, &mut truth_markers);
        truth_angles.push(a);
        poses.push(pose);
        feathers.push(tips);
    }

    let cameras = study_cameras();
    let xypts = film(&cameras, &truth_markers, &phases, &o.filming, &mut rng);
    Bird {
        cameras,
        xypts,
        truth: Truth {
            body: flight.body,
            poses,
            angles: truth_angles,
            feathers,
            markers: truth_markers,
        },
    }
}

/// The hip flies a straight line at `o.speed_m_s`, descending at `o.descent_deg`, through a point
/// 4 cm left of the cameras' target at mid-take.
fn travelling_body(o: &BirdOptions) -> BodyFrame {
    let up = V3::new(0.0, 0.0, 1.0);
    let dsc = o.descent_deg.to_radians();
    let velocity = V3::new(o.speed_m_s * dsc.cos(), 0.0, -o.speed_m_s * dsc.sin());
    let t_mid = 0.5 * o.n_frames as f64 / o.fps;
    let hip0 = -velocity * t_mid + V3::new(0.0, 0.04, 0.0);
    BodyFrame::from_line(HIP, hip0, velocity, up, o.fps)
}

/// The study's wingbeat at phase `psi`.
fn chain_at(psi: f64) -> Chain {
    Chain {
        elevation: (10.0 + 45.0 * psi.cos()).to_radians(),
        protraction: (15.0 + 20.0 * psi.sin()).to_radians(),
        swivel: (10.0 * psi.sin()).to_radians(),
        elbow: (135.0 + 30.0 * (psi - 0.4).cos()).to_radians(),
        wrist: (150.0 + 25.0 * (psi - 0.6).cos()).to_radians(),
        pronation: (5.0 * psi.sin()).to_radians(),
    }
}

/// A right wing in body axes (forward, left, up) from the hip, in one frame.
struct BodyWing {
    /// The joints.
    joints: Pose,
    /// The arm plane's dorsal normal.
    normal: V3,
    /// Unit directions of the forearm and the manus.
    forearm: V3,
    manus: V3,
    /// The included wrist angle, radians.
    wrist: f64,
}

impl BodyWing {
    fn new(rig: &Rig, chain: &Chain) -> BodyWing {
        let [lh, lf, lm] = BoneName::ALL.map(|b| rig.bones.get(b).length);
        let ([e_o, w_o, m_o], nrm) = forward(chain, [lh, lf, lm]);
        let fd = (w_o - e_o) / lf;
        let md = (m_o - w_o) / lm;
        let s_b = V3::from(rig.shoulder_from_hip);
        let (e_b, w_b, m_b) = (s_b + e_o, s_b + w_o, s_b + m_o);
        BodyWing {
            joints: Pose {
                shoulder: s_b,
                elbow: e_b,
                wrist: w_b,
                manus_tip: m_b,
            },
            normal: nrm,
            forearm: fd,
            manus: md,
            wrist: chain.wrist,
        }
    }

    /// The tip and the midpoint of feather `name` when the rig has it: marked feathers fan behind
    /// their bone (`bone_dir`), `alpha_deg` towards its distal end, spreading as the wrist extends.
    fn feather(&self, rig: &Rig, name: &str, bone_dir: V3, alpha_deg: f64) -> Option<(V3, V3)> {
        let fwd = V3::new(1.0, 0.0, 0.0);
        let spread = 0.7 + 0.3 * ((self.wrist.to_degrees() - 125.0) / 50.0);
        let back = {
            let v = self.normal.cross(&bone_dir).normalize();
            if v.dot(&fwd) > 0.0 { -v } else { v }
        };
        let fe = rig.feather(name)?;
        let ins = insertion(&self.joints, fe.bone, fe.at);
        let a = (alpha_deg * spread).to_radians();
        let dir = back * a.cos() + bone_dir * a.sin();
        Some((ins + dir * fe.length, ins + dir * (0.5 * fe.length)))
    }
}

/// What stays the same over a flight: the rig, the options, the body, the feather plan and the
/// markers' landmarks with their ventral offsets.
struct Flight<'a> {
    rig: &'a Rig,
    o: &'a BirdOptions,
    body: BodyFrame,
    plan: FeatherPlan,
    landmarks: Vec<(&'static str, f64)>,
}

impl Flight<'_> {
    /// Frame `f` at phase `psi`: its pose, truth angles and feather tips (NaN when the rig's curve
    /// cannot be laid); the markers' true positions go into `truth_markers`.
    fn frame(&self, f: usize, psi: f64, truth_markers: &mut Tracks3d) -> (Pose, Angles, Vec<V3>) {
        let (rig, o, body) = (self.rig, self.o, &self.body);
        let wing = BodyWing::new(rig, &chain_at(psi));
        let to_world = |v: V3| body.reference_at(f) + body.from_body(&mirror(o.side, v));
        let j = &wing.joints;
        let pose = Pose {
            shoulder: to_world(j.shoulder),
            elbow: to_world(j.elbow),
            wrist: to_world(j.wrist),
            manus_tip: to_world(j.manus_tip),
        };
        let exact = self.place_markers(f, &wing, &to_world, truth_markers);
        let ctrl = control_points(rig, o.side, &exact, body, &pose, 0);
        let tips = ctrl
            .and_then(|c| feather_tips(rig, &pose, c, &self.plan).ok())
            .map_or_else(|| vec![V3::repeat(f64::NAN); rig.feathers.len()], |t| t.0);
        (pose, angles(&pose, body, o.side), tips)
    }

    /// Sets each marker's true position in frame `f` of `truth_markers`, and returns the exact
    /// landmarks (on the skeleton, not off it) as one frame of markers for the feather curve.
    fn place_markers(
        &self,
        f: usize,
        wing: &BodyWing,
        to_world: &impl Fn(V3) -> V3,
        truth_markers: &mut Tracks3d,
    ) -> Markers {
        let rig = self.rig;
        let p9 = wing.feather(rig, "p9", wing.manus, 70.0);
        let p4 = wing.feather(rig, "p4", wing.manus, 30.0);
        let s2 = wing.feather(rig, "s2", wing.forearm, -5.0);
        let j = &wing.joints;
        let hip_b = V3::zeros();
        let landmark_pos = |l: &str| -> Option<V3> {
            Some(match l {
                SHOULDER => j.shoulder,
                ELBOW => j.elbow,
                WRIST => j.wrist,
                MANUS => j.manus_tip,
                HIP => hip_b,
                ANKLE => hip_b + V3::new(-0.02, 0.0, -0.015),
                P9_TIP => p9?.0,
                P9_MID => p9?.1,
                P4_TIP => p4?.0,
                P4_MID => p4?.1,
                S2_TIP => s2?.0,
                _ => return None,
            })
        };
        let mut exact = Markers::new(1);
        for (k, (l, off)) in self.landmarks.iter().enumerate() {
            if let Some(p) = landmark_pos(l) {
                exact.insert(l, vec![Some(to_world(p))], vec![Provenance::Measured]);
                // Glued on the skin, a little ventral of the landmark: of the arm's plane for the
                // wing's markers, of the body (down) for the body's, so each rides rigidly on
                // what it is glued to.
                let ventral = if matches!(*l, SHOULDER | HIP | ANKLE) {
                    V3::new(0.0, 0.0, 1.0)
                } else {
                    wing.normal
                };
                let m = to_world(p - ventral * *off);
                truth_markers.set(
                    k,
                    f,
                    Sample3 {
                        xyz: m.into(),
                        provenance: Provenance::Measured,
                        cameras: 0,
                        residual: f64::NAN,
                    },
                );
            }
        }
        exact
    }
}

/// Geometry is built for a right wing in body axes (forward, left, up); a left wing mirrors y.
fn mirror(side: Side, v: V3) -> V3 {
    if side == Side::Left {
        V3::new(v.x, -v.y, v.z)
    } else {
        v
    }
}
