//! A synthetic bird that flies a rig with a parametric wingbeat, seen by the study's two cameras.
//! Defaults come from the study: 13 Hz, 52% downstroke, 4.4 m/s descending at 13 degrees, 500 fps.
//! Markers sit slightly off their landmarks (towards the ventral side), pixel noise is added, and
//! occlusion gaps fall in the upstroke, longer for proximal markers. Ground truth (joints, angles,
//! feather tips) is computed with the same definitions the fit uses, so errors can be measured.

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
use crate::wing::markers::Markers;
use crate::wing::pose::{Chain, Pose, forward};
use crate::wing::rig::{BoneName, Rig, Side, base_landmark};

#[derive(Debug, Clone, Copy)]
pub struct BirdOptions {
    pub seed: u64,
    pub fps: f64,
    pub n_frames: usize,
    pub frequency_hz: f64,
    pub downstroke_fraction: f64,
    pub speed_m_s: f64,
    pub descent_deg: f64,
    /// How the cameras digitise it: pixel noise and occlusion gaps.
    pub filming: Filming,
    pub side: Side,
}

impl Default for BirdOptions {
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

pub struct Truth {
    pub body: BodyFrame,
    pub poses: Vec<Pose>,
    pub angles: Vec<Angles>,
    pub feathers: Vec<Vec<V3>>,
    /// Marker positions without noise, metres.
    pub markers: Tracks3d,
}

pub struct Bird {
    pub cameras: Vec<Camera>,
    pub xypts: Tracks2d,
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
        .filter_map(|m| base_landmark(&m.landmark).map(|l| (l, -m.offset.vector().z)))
        .collect()
}

pub fn fly(rig: &Rig, o: &BirdOptions) -> Bird {
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let phase0: f64 = rng.gen_range(0.0..1.0);
    let up = V3::new(0.0, 0.0, 1.0);
    let dsc = o.descent_deg.to_radians();
    let velocity = V3::new(o.speed_m_s * dsc.cos(), 0.0, -o.speed_m_s * dsc.sin());
    let t_mid = 0.5 * o.n_frames as f64 / o.fps;
    let hip0 = -velocity * t_mid + V3::new(0.0, 0.04, 0.0);
    let body = BodyFrame::from_line("hip", hip0, velocity, up, o.fps);
    let [lh, lf, lm] = BoneName::ALL.map(|b| rig.bones.get(b).length);
    // Geometry is built for a right wing in body axes (forward, left, up); a left wing mirrors y.
    let mirror = |v: V3| {
        if o.side == Side::Left {
            V3::new(v.x, -v.y, v.z)
        } else {
            v
        }
    };
    let fwd = V3::new(1.0, 0.0, 0.0);
    let landmarks = marker_landmarks(rig);
    let names: Vec<String> = landmarks.iter().map(|(l, _)| l.to_string()).collect();
    let mut truth_markers = Tracks3d::new(names.clone(), o.n_frames);
    truth_markers.fps = Some(o.fps);
    let mut poses = Vec::with_capacity(o.n_frames);
    let mut truth_angles = Vec::with_capacity(o.n_frames);
    let mut feathers = Vec::with_capacity(o.n_frames);
    let mut phases = Vec::with_capacity(o.n_frames);
    // The true feathers lie on the rig's own curve, as the fit lays them: this generator flies
    // the fit's model (`synth::independent` does not).
    let plan = FeatherPlan::of_rig(rig);
    for f in 0..o.n_frames {
        let t = f as f64 / o.fps;
        let psi = phase(t, o, phase0);
        phases.push(psi);
        let chain = Chain {
            elevation: (10.0 + 45.0 * psi.cos()).to_radians(),
            protraction: (15.0 + 20.0 * psi.sin()).to_radians(),
            swivel: (10.0 * psi.sin()).to_radians(),
            elbow: (135.0 + 30.0 * (psi - 0.4).cos()).to_radians(),
            wrist: (150.0 + 25.0 * (psi - 0.6).cos()).to_radians(),
            pronation: (5.0 * psi.sin()).to_radians(),
        };
        let wr = chain.wrist;
        let ([e_o, w_o, m_o], nrm) = forward(&chain, [lh, lf, lm]);
        let fd = (w_o - e_o) / lf;
        let md = (m_o - w_o) / lm;
        let s_b = V3::from(rig.shoulder_from_hip);
        let (e_b, w_b, m_b) = (s_b + e_o, s_b + w_o, s_b + m_o);
        let to_world = |v: V3| body.reference_at(f) + body.from_body(&mirror(v));
        let pose = Pose {
            shoulder: to_world(s_b),
            elbow: to_world(e_b),
            wrist: to_world(w_b),
            manus_tip: to_world(m_b),
        };
        // Marked feathers: a fan behind each bone that spreads as the wrist extends.
        let spread = 0.7 + 0.3 * ((wr.to_degrees() - 125.0) / 50.0);
        let back = |bone_dir: V3| {
            let v = nrm.cross(&bone_dir).normalize();
            if v.dot(&fwd) > 0.0 { -v } else { v }
        };
        let body_pose = Pose {
            shoulder: s_b,
            elbow: e_b,
            wrist: w_b,
            manus_tip: m_b,
        };
        let tip = |name: &str, bone_dir: V3, alpha_deg: f64| -> Option<(V3, V3)> {
            let fe = rig.feather(name)?;
            let ins = insertion(&body_pose, fe.bone, fe.at);
            let a = (alpha_deg * spread).to_radians();
            let dir = back(bone_dir) * a.cos() + bone_dir * a.sin();
            Some((ins + dir * fe.length, ins + dir * (0.5 * fe.length)))
        };
        let p9 = tip("p9", md, 70.0);
        let p4 = tip("p4", md, 30.0);
        let s2 = tip("s2", fd, -5.0);
        let hip_b = V3::zeros();
        let landmark_pos = |l: &str| -> Option<V3> {
            Some(match l {
                "shoulder" => s_b,
                "elbow" => e_b,
                "wrist" => w_b,
                "manus" => m_b,
                "hip" => hip_b,
                "ankle" => hip_b + V3::new(-0.02, 0.0, -0.015),
                "p9_tip" => p9?.0,
                "p9_mid" => p9?.1,
                "p4_tip" => p4?.0,
                "p4_mid" => p4?.1,
                "s2_tip" => s2?.0,
                _ => return None,
            })
        };
        let mut exact = Markers::new(1);
        for (k, (l, off)) in landmarks.iter().enumerate() {
            if let Some(p) = landmark_pos(l) {
                exact.insert(l, vec![Some(to_world(p))], vec![Provenance::Measured]);
                // Glued on the skin, a little ventral of the landmark: of the arm's plane for the
                // wing's markers, of the body (down) for the body's, so each rides rigidly on
                // what it is glued to.
                let ventral = if matches!(*l, "shoulder" | "hip" | "ankle") {
                    V3::new(0.0, 0.0, 1.0)
                } else {
                    nrm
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
        let ctrl = control_points(rig, o.side, &exact, &body, &pose, 0);
        let tips = ctrl
            .and_then(|c| feather_tips(rig, &pose, c, &plan).ok())
            .map_or_else(|| vec![V3::repeat(f64::NAN); rig.feathers.len()], |t| t.0);
        truth_angles.push(angles(&pose, &body, o.side));
        poses.push(pose);
        feathers.push(tips);
    }

    let cameras = study_cameras();
    let mut xypts = film(
        &cameras,
        &truth_markers,
        &names,
        &phases,
        &o.filming,
        &mut rng,
    );
    xypts.fps = Some(o.fps);
    Bird {
        cameras,
        xypts,
        truth: Truth {
            body,
            poses,
            angles: truth_angles,
            feathers,
            markers: truth_markers,
        },
    }
}
