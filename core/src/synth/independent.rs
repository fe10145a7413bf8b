//! A synthetic bird whose ground truth is made without wingfit's fitting code, so that a fit tested
//! on it can be shown wrong where the fit's model is. It owns its own arm (a ball-joint shoulder and
//! hinge-like elbow and wrist composed from quaternions), markers glued 1-5 mm off the joints in
//! each bone's frame with slow skin slide, a manus marker anywhere on the distal 40% of the manus,
//! feathers fanned by their own rule, deviated per seed and bent along circular arcs, a travelling
//! or wind-tunnel body, the truth angles from their definitions, and the study cameras' view of it
//! all with pixel noise and upstroke occlusions. From the rig it reads only data: bone and feather
//! lengths, where feathers insert, and which markers exist and what they are glued to.
//! It may not use the fit's code (`fit`, `lsq`, `feathers`, `nurbs`, `markers`, the pose and angle
//! functions), `bird::fly` or wingfit-export: core/tests/independent_bird.rs fails if it does.

use std::f64::consts::{PI, TAU};

use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, UnitSphere};
use serde::Serialize;

use crate::V3;
use crate::capture::tracks::{Provenance, Sample3, Tracks3d};
use crate::synth::bird::{Bird, Truth};
use crate::synth::{Filming, film, study_cameras};
use crate::wing::body::BodyFrame;
use crate::wing::kinematics::Angles;
use crate::wing::landmark::{ANKLE, ELBOW, HIP, MANUS, SHOULDER, WRIST, landmark_key};
use crate::wing::pose::Pose;
use crate::wing::rig::{BoneName, Rig, Side};

/// What the independent bird does and how it is filmed.
#[derive(Debug, Clone, Copy)]
pub struct IndependentOptions {
    /// Seeds every random draw: the same options give the same bird.
    pub seed: u64,
    /// Frames per second.
    pub fps: f64,
    /// Frames to make.
    pub n_frames: usize,
    /// Wingbeat frequency, Hz (small birds: 13-18).
    pub frequency_hz: f64,
    /// Fraction of a beat spent in the downstroke; held to 0.35-0.65, where the phase warp that
    /// makes it stays monotonic.
    pub downstroke_fraction: f64,
    /// Flight speed along the path, m/s (not used in a wind tunnel).
    pub speed_m_s: f64,
    /// Descent angle of the path below the horizontal, degrees (not used in a wind tunnel).
    pub descent_deg: f64,
    /// How the cameras digitise it: pixel noise and occlusion gaps.
    pub filming: Filming,
    /// The wing that is flown and filmed (a left wing mirrors the right one).
    pub side: Side,
    /// The bird holds station (a wind tunnel): forward is +x, the body drifts a few millimetres,
    /// and there are no hip or ankle markers.
    pub wind_tunnel: bool,
    /// Peak skin slide of a skin marker about its glued place, metres.
    pub skin_slide_m: f64,
}

impl Default for IndependentOptions {
    /// 15 Hz, 52% downstroke, 4.5 m/s descending at 8 degrees, 150 frames at 500 fps, a right
    /// wing, 0.5 mm of skin slide, the study's filming with points outside the picture dropped.
    fn default() -> Self {
        IndependentOptions {
            seed: 1,
            fps: 500.0,
            n_frames: 150,
            frequency_hz: 15.0,
            downstroke_fraction: 0.52,
            speed_m_s: 4.5,
            descent_deg: 8.0,
            filming: Filming {
                clip_to_image: true,
                ..Filming::default()
            },
            side: Side::Right,
            wind_tunnel: false,
            skin_slide_m: 0.0005,
        }
    }
}

/// Joint markers sit this far off their joints, metres.
pub const JOINT_OFFSET_M: [f64; 2] = [0.001, 0.005];
/// The manus marker sits this far along the manus, as fractions of its length.
pub const MANUS_ALONG: [f64; 2] = [0.6, 1.0];

/// A marker glued on skin, as drawn for this seed. Offsets are for a right wing (a left wing
/// mirrors them) in the frame of what the marker is glued to: a bone's frame has x along the bone,
/// y towards the leading edge and z dorsal; the body's is (forward, left, up).
#[derive(Debug, Clone, Serialize)]
pub struct DrawnMarker {
    /// The rig landmark it marks.
    pub landmark: String,
    /// `body` or a bone.
    pub on: String,
    /// From the joint (the manus marker: from its spot on the manus's axis), metres.
    pub offset_m: [f64; 3],
    /// The length of `offset_m`, metres.
    pub distance_m: f64,
    /// A marker along a bone (the manus marker, or one of the rig's own): its spot on the axis, as a
    /// fraction of the bone from its proximal joint.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub along: Option<f64>,
    /// Peak skin slide about the glued place, metres.
    pub slide_m: f64,
}

/// A feather as drawn for this seed.
#[derive(Debug, Clone, Serialize)]
pub struct DrawnFeather {
    /// The rig's name for the feather.
    pub name: String,
    /// The quill's offset from the rig's insertion point, in its bone's frame, metres.
    pub insertion_offset_m: [f64; 3],
    /// Deviation from the fan rule in the wing plane, towards distal, degrees.
    pub yaw_deg: f64,
    /// Deviation from the fan rule out of the wing plane, dorsal, degrees.
    pub pitch_deg: f64,
    /// Rest bend of the shaft from insertion to tip, degrees; load changes it by +-40% over a beat.
    pub bend_deg: f64,
    /// Where the bend turns the shaft: 0 = ventrally, +-90 = within the vane.
    pub curl_deg: f64,
}

/// What was drawn for this seed, beyond the truth a `Bird` carries.
#[derive(Debug, Clone, Serialize)]
pub struct Drawn {
    /// The skin markers, in the rig's order (feather markers are not listed).
    pub markers: Vec<DrawnMarker>,
    /// Every rig feather, in rig order.
    pub feathers: Vec<DrawnFeather>,
    /// Fraction of a beat at frame 0.
    pub phase0: f64,
    /// Wind tunnel: the shoulder's drift amplitude in body axes, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drift_m: Option<[f64; 3]>,
}

/// One feather's shaft in one frame, in world coordinates: a circular arc from its insertion.
#[derive(Debug, Clone, Copy)]
pub struct Shaft {
    /// Where the quill leaves the bone, world, metres.
    pub insertion: V3,
    /// Unit direction of the shaft at the insertion.
    pub tangent: V3,
    /// Unit direction, perpendicular to `tangent`, that the shaft curves towards.
    pub curl: V3,
    /// The angle between the tangents at the insertion and the tip, radians.
    pub bend_rad: f64,
    /// Arc length, metres: the rig's feather length.
    pub length: f64,
    /// Where the fan rule alone would aim the feather (no deviation, no bend).
    pub fan: V3,
}

impl Shaft {
    /// The point at arc length `s` from the insertion.
    pub fn point(&self, s: f64) -> V3 {
        if self.bend_rad.abs() < 1e-12 {
            return self.insertion + self.tangent * s;
        }
        let r = self.length / self.bend_rad;
        let a = s / r;
        self.insertion + self.tangent * (r * a.sin()) + self.curl * (r * (1.0 - a.cos()))
    }

    /// The feather's tip: the end of the arc.
    pub fn tip(&self) -> V3 {
        self.point(self.length)
    }
}

/// The independent generator's output: a `Bird` like the study generator's, plus what it drew.
pub struct IndependentBird {
    /// Cameras, 2D tracks and truth.
    pub bird: Bird,
    /// What was drawn for the seed.
    pub drawn: Drawn,
    /// Per frame, per rig feather (rig order).
    pub shafts: Vec<Vec<Shaft>>,
}

/// One seed's wingbeat, degrees.
struct Beat {
    /// Humerus elevation: mean and amplitude (top of the stroke at phase 0).
    elevation: [f64; 2],
    /// Humerus protraction: mean and amplitude (forward in the downstroke).
    protraction: [f64; 2],
    /// Humerus long-axis rotation: least (mid-downstroke) and most (mid-upstroke). Past 90 degrees
    /// the arm plane stands beyond vertical, as in a supinated upstroke.
    twist: [f64; 2],
    /// Included elbow and wrist angles: most flexed and most extended.
    elbow: [f64; 2],
    wrist: [f64; 2],
    /// Amplitudes of the elbow's motion out of its flexion plane and of the manus's pronation.
    elbow_out: f64,
    pronation: f64,
    /// A slow change of stroke amplitude from beat to beat: frequency (Hz) and phase.
    modulation: [f64; 2],
}

impl Beat {
    fn draw(rng: &mut ChaCha8Rng) -> Beat {
        Beat {
            elevation: [rng.gen_range(0.0..8.0), rng.gen_range(36.0..44.0)],
            protraction: [rng.gen_range(-20.0..-10.0), rng.gen_range(15.0..25.0)],
            twist: [rng.gen_range(-15.0..-5.0), rng.gen_range(100.0..110.0)],
            elbow: [rng.gen_range(110.0..118.0), rng.gen_range(158.0..165.0)],
            wrist: [rng.gen_range(120.0..128.0), rng.gen_range(162.0..170.0)],
            elbow_out: rng.gen_range(2.0..5.0),
            pronation: rng.gen_range(4.0..8.0),
            modulation: [rng.gen_range(1.0..2.5), rng.gen_range(0.0..TAU)],
        }
    }
}

/// The joint rotations of one instant, radians; elbow and wrist as flexion from straight.
struct JointAngles {
    elevation: f64,
    protraction: f64,
    twist: f64,
    elbow_flex: f64,
    elbow_out: f64,
    wrist_flex: f64,
    pronation: f64,
}

/// Wingbeat phase in [0, 2 pi), the downstroke filling [0, pi). A smooth warp of the beat
/// fraction (not a piecewise-linear one) keeps joint velocities continuous at the stroke reversals.
fn phase(t: f64, o: &IndependentOptions, phase0: f64) -> f64 {
    let d = o.downstroke_fraction.clamp(0.35, 0.65);
    let s = (t * o.frequency_hz + phase0).rem_euclid(1.0);
    let k = PI * (1.0 - 2.0 * d) / (1.0 - (TAU * d).cos());
    (TAU * s + k * (1.0 - (TAU * s).cos())).clamp(0.0, TAU - 1e-12)
}

fn joint_angles(b: &Beat, psi: f64, t: f64) -> JointAngles {
    // Amplitudes only shrink (by up to 6%), so the elbow's and wrist's extension limits hold.
    let m = 1.0 - 0.06 * (0.5 + 0.5 * (TAU * b.modulation[0] * t + b.modulation[1]).sin());
    // Extension peaks a little before mid-downstroke and is least in the upstroke.
    let ext = |lag: f64| 0.5 + 0.5 * (psi - lag * PI).cos();
    let elbow = b.elbow[0] + (b.elbow[1] - b.elbow[0]) * m * ext(0.45);
    let wrist = b.wrist[0] + (b.wrist[1] - b.wrist[0]) * m * ext(0.5);
    let twist = b.twist[0] + (b.twist[1] - b.twist[0]) * (0.5 - 0.5 * (psi - 0.5 * PI).cos());
    JointAngles {
        elevation: (b.elevation[0] + b.elevation[1] * m * psi.cos()).to_radians(),
        protraction: (b.protraction[0] + b.protraction[1] * m * psi.sin()).to_radians(),
        twist: twist.to_radians(),
        elbow_flex: (180.0 - elbow).to_radians(),
        elbow_out: (b.elbow_out * psi.sin()).to_radians(),
        wrist_flex: (180.0 - wrist).to_radians(),
        pronation: (b.pronation * psi.sin()).to_radians(),
    }
}

/// Bone frames of a right wing in body axes (forward, left, up): each maps x to along the bone,
/// y to its leading edge, z to its dorsal side.
struct Arm {
    humerus: UnitQuaternion<f64>,
    forearm: UnitQuaternion<f64>,
    manus: UnitQuaternion<f64>,
}

fn arm(j: &JointAngles) -> Arm {
    let (x, y, z) = (Vector3::x_axis(), Vector3::y_axis(), Vector3::z_axis());
    let rot = UnitQuaternion::from_axis_angle;
    // At rest the wing is spread flat and straight out to the right: along -left, leading edge
    // forward, dorsal side up.
    let rest = UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[
        V3::new(0.0, -1.0, 0.0),
        V3::new(1.0, 0.0, 0.0),
        V3::new(0.0, 0.0, 1.0),
    ]));
    // Elevation turns the humerus about the body's forward axis, then protraction swings it about
    // the vertical, so the two are exactly the angles measured above and within the horizontal.
    // The long-axis rotation turns the bone's own frame and leaves its direction alone.
    let humerus = rot(&z, j.protraction) * rot(&x, -j.elevation) * rest * rot(&x, j.twist);
    // The elbow flexes the forearm towards the leading edge, the wrist folds the manus back.
    let forearm = humerus * rot(&z, j.elbow_flex) * rot(&y, j.elbow_out);
    let manus = forearm * rot(&z, -j.wrist_flex) * rot(&x, j.pronation);
    Arm {
        humerus,
        forearm,
        manus,
    }
}

/// Two slow sinusoids with random directions and phases; |slide| <= peak.
#[derive(Clone, Copy)]
struct Slide {
    dirs: [V3; 2],
    hz: [f64; 2],
    phase: [f64; 2],
    amplitude: f64,
}

impl Slide {
    fn draw(rng: &mut ChaCha8Rng, peak: f64) -> Slide {
        let mut dir = || V3::from(UnitSphere.sample(&mut *rng));
        let dirs = [dir(), dir()];
        Slide {
            dirs,
            hz: [rng.gen_range(0.5..2.0), rng.gen_range(2.0..5.0)],
            phase: [rng.gen_range(0.0..TAU), rng.gen_range(0.0..TAU)],
            amplitude: 0.5 * peak,
        }
    }

    fn at(&self, t: f64) -> V3 {
        (0..2)
            .map(|k| self.dirs[k] * (self.amplitude * (TAU * self.hz[k] * t + self.phase[k]).sin()))
            .sum()
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Frame {
    Body,
    Bone(BoneName),
}

#[derive(Clone, Copy, PartialEq)]
enum Joint {
    Shoulder,
    Elbow,
    Wrist,
}

#[derive(Clone, Copy)]
enum Glue {
    /// Off a joint by a constant offset in `frame`.
    Joint {
        joint: Joint,
        frame: Frame,
        offset: V3,
        slide: Slide,
    },
    /// On a bone: `along` of the way from its proximal joint, plus an offset square to its axis.
    Along {
        bone: BoneName,
        along: f64,
        offset: V3,
        slide: Slide,
    },
    /// On the body, at a point in body axes from the body's reference.
    Body { at: V3, slide: Slide },
    /// At arc length `fraction` of a feather's shaft.
    Feather { index: usize, fraction: f64 },
}

struct FeatherDraw {
    offset: V3,
    yaw: f64,
    pitch: f64,
    bend: f64,
    curl: f64,
}

fn unit_perpendicular(rng: &mut ChaCha8Rng, axis: V3) -> V3 {
    loop {
        let v = V3::from(UnitSphere.sample(rng));
        let p = v - axis * v.dot(&axis);
        if p.norm() > 0.1 {
            return p.normalize();
        }
    }
}

/// The glue of each rig marker this bird carries, in the rig's order. A dorsal duplicate is left
/// out: this bird has one glue spot per landmark.
fn glue_markers(
    rig: &Rig,
    o: &IndependentOptions,
    rng: &mut ChaCha8Rng,
) -> Vec<(String, String, Glue)> {
    let mut out: Vec<(String, String, Glue)> = Vec::new();
    for m in &rig.markers {
        let Some(l) = landmark_key(&m.landmark) else {
            continue;
        };
        if l != m.landmark || out.iter().any(|(n, _, _)| n == l) {
            continue;
        }
        if o.wind_tunnel && matches!(l, HIP | ANKLE) {
            continue;
        }
        let frame = match m.on.as_str() {
            "body" => Some(Frame::Body),
            s => BoneName::ALL
                .into_iter()
                .find(|b| b.as_str() == s)
                .map(Frame::Bone),
        };
        let slide = Slide::draw(rng, o.skin_slide_m);
        let glue = match l {
            SHOULDER | ELBOW | WRIST => {
                let joint = match l {
                    SHOULDER => Joint::Shoulder,
                    ELBOW => Joint::Elbow,
                    _ => Joint::Wrist,
                };
                let default = match joint {
                    Joint::Shoulder => Frame::Body,
                    Joint::Elbow => Frame::Bone(BoneName::Humerus),
                    Joint::Wrist => Frame::Bone(BoneName::Forearm),
                };
                let dir = V3::from(UnitSphere.sample(rng));
                let offset = dir * rng.gen_range(JOINT_OFFSET_M[0]..JOINT_OFFSET_M[1]);
                Glue::Joint {
                    joint,
                    frame: frame.unwrap_or(default),
                    offset,
                    slide,
                }
            }
            MANUS => {
                let along = rng.gen_range(MANUS_ALONG[0]..MANUS_ALONG[1]);
                let offset = unit_perpendicular(rng, V3::x())
                    * rng.gen_range(JOINT_OFFSET_M[0]..JOINT_OFFSET_M[1]);
                Glue::Along {
                    bone: BoneName::Manus,
                    along,
                    offset,
                    slide,
                }
            }
            // A marker of the rig's own on a bone: near where the rig says, off the bone's axis
            // as the joint markers are.
            _ if let Some(Frame::Bone(bone)) = frame => {
                let at = m.at.unwrap_or(0.5);
                let along = (at + rng.gen_range(-0.05..0.05)).clamp(0.0, 1.0);
                let offset = unit_perpendicular(rng, V3::x())
                    * rng.gen_range(JOINT_OFFSET_M[0]..JOINT_OFFSET_M[1]);
                Glue::Along {
                    bone,
                    along,
                    offset,
                    slide,
                }
            }
            HIP => Glue::Body {
                at: V3::zeros(),
                slide,
            },
            // Tucked under the body, behind and below the hip.
            ANKLE => Glue::Body {
                at: V3::new(-0.02, 0.0, -0.015),
                slide,
            },
            // A body marker of the rig's own: this bird has no place for it.
            _ if frame.is_some() => continue,
            _ => {
                // A feather marker: `pN_tip` or `pN_mid`, on the feather `on` names.
                let (name, part) = l.rsplit_once('_').unwrap_or((l, "tip"));
                let name = m.on.strip_prefix("feather:").unwrap_or(name);
                let Some(index) = rig.feathers.iter().position(|f| f.name == name) else {
                    continue;
                };
                let fraction = if part == "mid" { 0.5 } else { 1.0 };
                Glue::Feather { index, fraction }
            }
        };
        out.push((l.to_owned(), m.on.clone(), glue));
    }
    out
}

/// The fan rule: a feather's angle from its bone's trailing direction towards the bone's distal
/// end, degrees, at joint extension `e` (0 = folded as far as this bird folds, 1 = spread).
/// Primaries fan from near-caudal (p1) to near-distal (p9) and close up along the manus as the
/// wrist folds; secondaries trail nearly square to the forearm and swing towards the elbow as it
/// flexes, so they keep trailing behind the body rather than turning with the forearm.
fn fan_deg(bone: BoneName, at: f64, e: f64) -> f64 {
    let spread = 0.3 + 0.7 * e.clamp(0.0, 1.0);
    let (folded, spread_out) = match bone {
        BoneName::Manus => (88.0, 15.0 + 65.0 * at),
        _ => (-60.0, 10.0 - 30.0 * (1.0 - at)),
    };
    folded + (spread_out - folded) * spread
}

/// Included angle between two vectors, degrees (180 = opposite).
fn included_deg(a: V3, b: V3) -> f64 {
    a.cross(&b).norm().atan2(a.dot(&b)).to_degrees()
}

/// The truth angles, from their definitions: the humerus's angle above the horizontal plane and,
/// within it, forward of the lateral axis; elbow and wrist included angles.
pub fn truth_angles(p: &Pose, body: &BodyFrame, side: Side) -> Angles {
    let h = p.elbow - p.shoulder;
    let forward = h.dot(&V3::from(body.forward));
    let lateral = h.dot(&(V3::from(body.left) * side.lateral_sign()));
    let up = h.dot(&V3::from(body.up));
    Angles {
        elevation_deg: up.atan2(forward.hypot(lateral)).to_degrees(),
        protraction_deg: forward.atan2(lateral).to_degrees(),
        elbow_deg: included_deg(p.shoulder - p.elbow, p.wrist - p.elbow),
        wrist_deg: included_deg(p.elbow - p.wrist, p.manus_tip - p.wrist),
    }
}

/// Flies `rig` through the study's two cameras for `o.n_frames` frames with truth made without
/// the fit's code: the 2D tracks (pixels, top-left origin, first pixel centre at 0), the truth
/// (metres, in a Z-up calibration frame), what was drawn for the seed and every feather's shaft.
/// The same options, seed included, give the same bird.
pub fn fly(rig: &Rig, o: &IndependentOptions) -> IndependentBird {
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let phase0: f64 = rng.gen_range(0.0..1.0);
    let beat = Beat::draw(&mut rng);
    let (body, drift) = body_frame(o, &mut rng);
    let glue = glue_markers(rig, o, &mut rng);
    let feather_draws = draw_feathers(rig, &mut rng);

    let names: Vec<String> = glue.iter().map(|(l, _, _)| l.clone()).collect();
    let mut truth_markers = Tracks3d::new(names.clone(), o.n_frames);
    truth_markers.fps = Some(o.fps);
    let mut poses = Vec::with_capacity(o.n_frames);
    let mut angles = Vec::with_capacity(o.n_frames);
    let mut feathers = Vec::with_capacity(o.n_frames);
    let mut shafts_all = Vec::with_capacity(o.n_frames);
    let mut phases = Vec::with_capacity(o.n_frames);
    for f in 0..o.n_frames {
        let t = f as f64 / o.fps;
        let psi = phase(t, o, phase0);
        phases.push(psi);
        let j = joint_angles(&beat, psi, t);
        let a = arm(&j);
        // Right-wing body axes relative to the body's reference from here on.
        let s_b = match drift {
            Some((amp, hz, ph)) => amp * (TAU * hz * t + ph).sin(),
            None => V3::from(rig.shoulder_from_hip),
        };
        let w = Placed::new(rig, o.side, &body, f, s_b, a);
        let pose = w.pose();
        let shafts = w.shafts(rig, &feather_draws, &j, psi);
        w.place_markers(&glue, &shafts, t, f, &mut truth_markers);
        angles.push(truth_angles(&pose, &body, o.side));
        poses.push(pose);
        feathers.push(shafts.iter().map(Shaft::tip).collect());
        shafts_all.push(shafts);
    }

    let cameras = study_cameras();
    let xypts = film(&cameras, &truth_markers, &phases, &o.filming, &mut rng);

    let drawn = Drawn {
        markers: drawn_markers(&glue),
        feathers: drawn_feathers(rig, &feather_draws),
        phase0,
        drift_m: drift.map(|(amp, _, _)| amp.into()),
    };
    IndependentBird {
        bird: Bird {
            cameras,
            xypts,
            truth: Truth {
                body,
                poses,
                angles,
                feathers,
                markers: truth_markers,
            },
        },
        drawn,
        shafts: shafts_all,
    }
}

/// The shoulder's drift in a wind tunnel: amplitude (body axes, metres), frequency (Hz), phase.
type Drift = (V3, f64, f64);

/// The body frame, and in a wind tunnel the shoulder's drift. Wind tunnel: the shoulder is the
/// reference and wanders about it; travelling: the hip flies a straight line through the
/// cameras' target at mid-take (and nothing is drawn).
fn body_frame(o: &IndependentOptions, rng: &mut ChaCha8Rng) -> (BodyFrame, Option<Drift>) {
    let up = V3::new(0.0, 0.0, 1.0);
    let t_mid = 0.5 * o.n_frames as f64 / o.fps;
    if o.wind_tunnel {
        let dir = V3::from(UnitSphere.sample(&mut *rng));
        let amp = rng.gen_range(0.0015..0.0025);
        let hz = rng.gen_range(2.0..4.0);
        let ph = rng.gen_range(0.0..TAU);
        let origin = V3::new(0.0, 0.04, 0.0);
        let body = BodyFrame::fixed(SHOULDER, origin, V3::x(), up, o.fps);
        (body, Some((dir * amp, hz, ph)))
    } else {
        let dsc = o.descent_deg.to_radians();
        let velocity = V3::new(o.speed_m_s * dsc.cos(), 0.0, -o.speed_m_s * dsc.sin());
        let hip0 = -velocity * t_mid + V3::new(0.0, 0.04, 0.0);
        (BodyFrame::from_line(HIP, hip0, velocity, up, o.fps), None)
    }
}

/// Each rig feather's quill offset, deviation and bend, in rig order.
fn draw_feathers(rig: &Rig, rng: &mut ChaCha8Rng) -> Vec<FeatherDraw> {
    rig.feathers
        .iter()
        .map(|_| FeatherDraw {
            // Quills sit on the trailing, ventral side of the bone.
            offset: V3::new(
                rng.gen_range(-0.0005..0.0005),
                -rng.gen_range(0.0005..0.0015),
                -rng.gen_range(0.0..0.001),
            ),
            // Each within 14 degrees: together at most 20 from the fan.
            yaw: rng.gen_range(-14.0f64..14.0).to_radians(),
            pitch: rng.gen_range(-14.0f64..14.0).to_radians(),
            bend: rng.gen_range(5.0f64..10.0).to_radians(),
            curl: rng.gen_range(-45.0f64..45.0).to_radians(),
        })
        .collect()
}

/// One frame's arm placed in the world: the joints in right-wing body axes relative to the body's
/// reference, the bone frames, and the map to world coordinates.
struct Placed<'a> {
    body: &'a BodyFrame,
    side: Side,
    /// The body's reference in this frame, world.
    anchor: V3,
    /// Bone lengths: humerus, forearm, manus, metres.
    lengths: [f64; 3],
    /// Shoulder, elbow, wrist and manus tip, right-wing body axes from the body's reference.
    s_b: V3,
    e_b: V3,
    w_b: V3,
    m_b: V3,
    /// The bone frames.
    a: Arm,
}

impl<'a> Placed<'a> {
    /// The arm `a` with its shoulder at `s_b` in frame `f` of `body`.
    fn new(rig: &Rig, side: Side, body: &'a BodyFrame, f: usize, s_b: V3, a: Arm) -> Placed<'a> {
        let [lh, lf, lm] = BoneName::ALL.map(|b| rig.bones.get(b).length);
        let e_b = s_b + a.humerus * V3::x() * lh;
        let w_b = e_b + a.forearm * V3::x() * lf;
        let m_b = w_b + a.manus * V3::x() * lm;
        Placed {
            body,
            side,
            anchor: body.reference_at(f),
            lengths: [lh, lf, lm],
            s_b,
            e_b,
            w_b,
            m_b,
            a,
        }
    }

    /// A direction in right-wing body axes, in the world.
    fn vec_world(&self, v: V3) -> V3 {
        self.body.from_body(&mirror(self.side, v))
    }

    /// A point in right-wing body axes from the body's reference, in the world.
    fn to_world(&self, p: V3) -> V3 {
        self.anchor + self.vec_world(p)
    }

    /// The joints, world.
    fn pose(&self) -> Pose {
        Pose {
            shoulder: self.to_world(self.s_b),
            elbow: self.to_world(self.e_b),
            wrist: self.to_world(self.w_b),
            manus_tip: self.to_world(self.m_b),
        }
    }

    /// Every rig feather's shaft (rig order) at joint angles `j` and phase `psi`.
    fn shafts(&self, rig: &Rig, draws: &[FeatherDraw], j: &JointAngles, psi: f64) -> Vec<Shaft> {
        let [_, lf, lm] = self.lengths;
        let a = &self.a;
        let elbow_inc = 180.0 - (j.elbow_flex.cos() * j.elbow_out.cos()).acos().to_degrees();
        let wrist_inc = 180.0 - j.wrist_flex.to_degrees();
        // Aerodynamic load in the downstroke pushes the tips up against their ventral curvature.
        let load = 1.0 - 0.4 * psi.sin();
        rig.feathers
            .iter()
            .zip(draws)
            .map(|(fe, d)| {
                let (q, start, len, e) = match fe.bone {
                    BoneName::Manus => (a.manus, self.w_b, lm, (wrist_inc - 110.0) / 65.0),
                    _ => (a.forearm, self.e_b, lf, (elbow_inc - 100.0) / 70.0),
                };
                let ins = start + q * (V3::x() * (fe.at * len) + d.offset);
                let th = fan_deg(fe.bone, fe.at, e).to_radians();
                let fan = q * V3::new(th.sin(), -th.cos(), 0.0);
                let (tw, p) = (th + d.yaw, d.pitch);
                let tangent = q * V3::new(tw.sin() * p.cos(), -tw.cos() * p.cos(), p.sin());
                let dorsal = q * V3::z();
                let dorsal = (dorsal - tangent * dorsal.dot(&tangent)).normalize();
                let in_vane = dorsal.cross(&tangent);
                let curl = -dorsal * d.curl.cos() + in_vane * d.curl.sin();
                Shaft {
                    insertion: self.to_world(ins),
                    tangent: self.vec_world(tangent),
                    curl: self.vec_world(curl),
                    bend_rad: d.bend * load,
                    length: fe.length,
                    fan: self.vec_world(fan),
                }
            })
            .collect()
    }

    /// Sets every glued marker's true position at time `t` (seconds) in frame `f` of
    /// `truth_markers`, in `glue`'s order.
    fn place_markers(
        &self,
        glue: &[(String, String, Glue)],
        shafts: &[Shaft],
        t: f64,
        f: usize,
        truth_markers: &mut Tracks3d,
    ) {
        for (k, (_, _, g)) in glue.iter().enumerate() {
            truth_markers.set(
                k,
                f,
                Sample3 {
                    xyz: self.marker(g, shafts, t).into(),
                    provenance: Provenance::Measured,
                    cameras: 0,
                    residual: f64::NAN,
                },
            );
        }
    }

    /// Where the marker glued by `g` is at time `t` (seconds), world.
    fn marker(&self, g: &Glue, shafts: &[Shaft], t: f64) -> V3 {
        let a = &self.a;
        let bone_frame = |fr: Frame| match fr {
            Frame::Body => UnitQuaternion::identity(),
            Frame::Bone(BoneName::Humerus) => a.humerus,
            Frame::Bone(BoneName::Forearm) => a.forearm,
            Frame::Bone(BoneName::Manus) => a.manus,
        };
        match *g {
            Glue::Joint {
                joint,
                frame,
                offset,
                slide,
            } => {
                let at = match joint {
                    Joint::Shoulder => self.s_b,
                    Joint::Elbow => self.e_b,
                    Joint::Wrist => self.w_b,
                };
                self.to_world(at + bone_frame(frame) * (offset + slide.at(t)))
            }
            Glue::Along {
                bone,
                along,
                offset,
                slide,
            } => {
                let (from, k) = match bone {
                    BoneName::Humerus => (self.s_b, 0),
                    BoneName::Forearm => (self.e_b, 1),
                    BoneName::Manus => (self.w_b, 2),
                };
                let r = bone_frame(Frame::Bone(bone));
                self.to_world(
                    from + r * (V3::x() * (along * self.lengths[k]) + offset + slide.at(t)),
                )
            }
            Glue::Body { at, slide } => self.to_world(at + slide.at(t)),
            Glue::Feather { index, fraction } => {
                let sh = &shafts[index];
                sh.point(fraction * sh.length)
            }
        }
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

/// The skin markers' glue as drawn (feather markers have none of their own).
fn drawn_markers(glue: &[(String, String, Glue)]) -> Vec<DrawnMarker> {
    glue.iter()
        .filter_map(|(l, on, g)| {
            let (offset, along, slide) = match *g {
                Glue::Joint { offset, slide, .. } => (offset, None, slide),
                Glue::Along {
                    along,
                    offset,
                    slide,
                    ..
                } => (offset, Some(along), slide),
                Glue::Body { at, slide } => (at, None, slide),
                Glue::Feather { .. } => return None,
            };
            Some(DrawnMarker {
                landmark: l.clone(),
                on: on.clone(),
                offset_m: offset.into(),
                distance_m: offset.norm(),
                along,
                slide_m: 2.0 * slide.amplitude,
            })
        })
        .collect()
}

/// The feathers as drawn, in rig order, in degrees.
fn drawn_feathers(rig: &Rig, draws: &[FeatherDraw]) -> Vec<DrawnFeather> {
    rig.feathers
        .iter()
        .zip(draws)
        .map(|(fe, d)| DrawnFeather {
            name: fe.name.clone(),
            insertion_offset_m: d.offset.into(),
            yaw_deg: d.yaw.to_degrees(),
            pitch_deg: d.pitch.to_degrees(),
            bend_deg: d.bend.to_degrees(),
            curl_deg: d.curl.to_degrees(),
        })
        .collect()
}
