//! The `lsq` pose solver: robust weighted least squares over every marker and every frame at once.
//!
//! Unknowns: per frame, the arm (`chain::Arm`: the arm frame's rotation, the elbow and wrist
//! angles and the pronation, stepped as a rotation vector and three angles); for the whole take,
//! the humerus and forearm lengths, each joint marker's constant offset in its bone's frame (or, for
//! the shoulder marker, in the body's), and each feather marker's distance from its feather's
//! insertion (and, for secondaries, its height above the arm plane). Markers sit off their joints, as the study's did; estimating where keeps the offsets
//! from bending the bone lengths and the joints. Priors hold the offsets near the rig's nominal
//! ones and the lengths near the median marker distances, so what the data cannot separate stays
//! where the rig and the markers put it.
//!
//! Terms: joint markers (SD `marker_sd_m`, or `unreliable_sd_m` for a marker the bone-length
//! report distrusts), feather markers (distance from their insertion, SD `feather_sd_m`: a feather
//! bends and swings, so these steer the swivel and the hand without pulling a joint off its own
//! marker), a Huber loss on each marker sample (outliers count linearly), and the angles' second
//! differences in rad/s^2 with an SD scaled to the wingbeat (`acceleration_sd`). The elbow's and
//! wrist's limits bound every step; the humerus is free. The per-frame part is banded (a frame couples with two neighbours each side) and
//! the take-wide part is a border, so each Gauss-Newton step is a few banded solves and one small
//! dense one (the Schur complement of the band). A long take (over `SAMPLE_FRAMES`) solves the
//! take-wide part on a sample of its frames, then every frame with it held: a band alone.
//!
//! It owns this solve; it reads `markers` and the `rig`, and may not import `fit` (the
//! orchestrator), which calls it.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use crate::V3;
use crate::band::Band;
use crate::capture::tracks::Provenance;
use crate::error::{Error, Result};
use crate::progress::Progress;
use crate::wing::body::BodyFrame;
use crate::wing::chain::{Arm, NEAR_STRAIGHT, mirror};
use crate::wing::landmark::{ELBOW, MANUS, SHOULDER, WRIST, landmark_key};
use crate::wing::markers::Markers;
use crate::wing::pose::{FramePose, JointStatus, Pose, ShoulderModel, shoulder_at};
use crate::wing::rig::{BoneName, Placement, Rig, Side};

/// How sure a rig is of a joint marker's nominal offset when it does not say, metres per axis.
pub const OFFSET_PRIOR_SD_M: f64 = 0.001;

/// Weights of the least-squares terms.
#[derive(Debug, Clone, Copy)]
pub struct LsqOptions {
    /// SD of a trusted joint marker about its modelled place, metres (noise and skin slide).
    pub marker_sd_m: f64,
    /// For a marker the bone-length report calls unreliable.
    pub unreliable_sd_m: f64,
    /// How far a feather marker may stray from its distance to its insertion, metres.
    pub feather_sd_m: f64,
    /// SD of a joint marker's offset about the rig's nominal one, metres, where the rig gives
    /// none (`offset_sd`). With one marker per bone the data cannot tell a marker's offset out of
    /// the arm's plane from the humerus's long-axis rotation, nor much of the rest from skin
    /// slide: what it cannot tell stays at the rig's word, so the rig's word should be tight.
    pub offset_prior_sd_m: f64,
    /// SD of the humerus and forearm lengths about the median marker distances, as a fraction.
    pub length_prior_fraction: f64,
    /// Expected angular acceleration, rad/s^2.
    pub acceleration_sd: f64,
    /// Residuals beyond this many SDs count linearly (Huber).
    pub huber_k: f64,
    /// Most Gauss-Newton iterations; the solve stops sooner when a step is rejected or negligible.
    pub iterations: usize,
    /// A take of more solved frames than this fits its take-wide parameters on this many
    /// (`SAMPLE_FRAMES`).
    pub sample_frames: usize,
}

impl LsqOptions {
    /// Defaults for a wing beating at `wingbeat_hz`: a joint swinging one radian at that rate
    /// accelerates by (2 pi f)^2 rad/s^2, and the smoothness term allows twice that, so it removes
    /// noise without flattening the beat (a fixed SD tuned at 13 Hz held an 18 Hz wrist back).
    pub fn for_wingbeat(wingbeat_hz: f64) -> LsqOptions {
        let w = 2.0 * std::f64::consts::PI * wingbeat_hz.clamp(1.0, 100.0);
        LsqOptions {
            marker_sd_m: 0.001,
            unreliable_sd_m: 0.004,
            feather_sd_m: 0.005,
            offset_prior_sd_m: OFFSET_PRIOR_SD_M,
            length_prior_fraction: 0.05,
            acceleration_sd: 2.0 * w * w,
            huber_k: 2.5,
            iterations: 20,
            sample_frames: SAMPLE_FRAMES,
        }
    }
}

/// What `solve_lsq` estimated for the whole take.
#[derive(Debug, Clone)]
pub struct LsqFit {
    /// One per frame of the take (`init`'s indexing): the solved frames' poses, in the
    /// calibration frame, metres; the frames the solve did not take are `init`'s.
    pub frames: Vec<FramePose>,
    /// Humerus, forearm, manus, metres (the manus is not estimated: one marker on it cannot tell
    /// its length from the marker's place along it).
    pub lengths: [f64; 3],
    /// Per joint marker (rig order): its landmark, placement and estimated offset (right-wing
    /// bone or body frame, metres).
    pub offsets: Vec<(&'static str, Placement, V3)>,
    /// Per feather marker: its landmark and its estimated distance from its feather's insertion.
    pub feather_distances: Vec<(&'static str, f64)>,
    /// Gauss-Newton iterations run (0 when no frame could be solved).
    pub iterations: usize,
}

const NP: usize = 6;

/// A step no larger than this in any unknown (radians, or metres for a length or an offset)
/// ends the solve: it moves no joint of a wing under half a metre long by more than about 10
/// micrometres, a hundredth of a marker's noise (on the sample the steps it saves, 6 of 17 at
/// the 1e-9 this was, moved the joints by 9e-9 m).
const NEGLIGIBLE_STEP: f64 = 1e-5;

/// A step that lowers the cost by less than this fraction of it ends the solve. On a long take
/// the largest of its many frames' steps stays above `NEGLIGIBLE_STEP` for as long as the
/// iterations last, the cost creeping down by 1e-5 to 2e-4 of itself a step (the robust weights
/// reweighted each step converge linearly): a 20,000-frame independent take ran all 20 steps
/// for 0.08% of cost after its fifth. Stopping there moved no joint of the independent birds'
/// 150-frame takes by more than 0.01 mm, nor the 20,000-frame take's RMS against its truth,
/// and halved that take's run (5.3 s to 3.0 s): `cargo test --release -p wingfit-core --test
/// fit_independent -- --nocapture`, `bash bench/long_take.sh 20000`.
const CONVERGED_GAIN: f64 = 1e-4;

/// A humerus or forearm length more than this fraction off its marker distance is the markers'
/// slide absorbed into the skeleton, not a bone: the fit refuses it (`wing::fit`) and solves the
/// take again with the marker lengths.
pub const LENGTH_BOUND: f64 = 0.1;

/// Once a step saves less than this fraction of the cost, the lengths have settled: after it
/// they moved by 0.06 mm at most on the takes measured (the independent birds, the starling, the
/// sample, a 20,000-frame take). A solve whose length is then beyond `LENGTH_BOUND` stops there,
/// since its answer will be refused: the starling's first solve stops after 3 steps, not 5, a
/// 200,000-frame take's after 3, not 6.
const SETTLED_GAIN: f64 = 1e-2;

/// Whether a fitted humerus or forearm length is more than `LENGTH_BOUND` off the one its
/// markers measure.
pub fn strays(fitted: f64, measured: f64) -> bool {
    (fitted - measured).abs() > LENGTH_BOUND * measured
}

/// How much less a gap-filled joint-marker sample counts than a measured one, as an SD factor:
/// a spline across a gap of a third of a wingbeat can be a centimetre off.
const FILLED_SD_FACTOR: f64 = 4.0;

/// One joint marker of the rig, with its global parameter block.
struct JointMarker {
    landmark: &'static str,
    place: Placement,
    /// Index of its offset's x in the global vector.
    g: usize,
}

/// One feather marker of the rig: its feather's bone and insertion (a fraction of the bone), and
/// the index of its distance from the insertion in the global vector.
struct FeatherMarker {
    landmark: &'static str,
    bone: BoneName,
    at: f64,
    g: usize,
    /// For a feather on the forearm: its marker's constant height above the arm plane (global
    /// index). The secondaries lie near the arm's plane, so this is what lets a secondary stand in
    /// for a missing elbow marker: a distance alone leaves the elbow two places on its circle.
    plane: Option<usize>,
}

/// One frame's observations, in right-wing body axes relative to the shoulder marker (or, for a
/// fitted shoulder centre, to that centre).
#[derive(Clone)]
struct Obs {
    /// (joint marker index, position, SD)
    joints: Vec<(usize, V3, f64)>,
    /// (feather marker index, position)
    feathers: Vec<(usize, V3)>,
}

struct Problem<'a> {
    joints: &'a [JointMarker],
    feathers: &'a [FeatherMarker],
    manus: f64,
    /// Whether the shoulder joint's offset from its marker is estimated (shoulder from a marker).
    shoulder_marker: Option<usize>,
    ng: usize,
    /// Per global parameter, which residuals it moves.
    owner: Vec<Owner>,
}

/// Which residuals of a frame a global parameter moves.
#[derive(Clone, Copy)]
enum Owner {
    /// The arm's joints (a length, or the shoulder marker's offset), so every residual.
    Model,
    /// Only this joint marker's (its offset).
    Joint(usize),
    /// Only this feather marker's (its distance or height).
    Feather(usize),
}

/// The proximal and distal joints of a bone, of the shoulder, elbow, wrist and manus tip.
fn bone_ends(b: BoneName, [s, e, w, m]: [V3; 4]) -> (V3, V3) {
    match b {
        BoneName::Humerus => (s, e),
        BoneName::Forearm => (e, w),
        BoneName::Manus => (w, m),
    }
}

const G_HUMERUS: usize = 0;
const G_FOREARM: usize = 1;

impl Problem<'_> {
    /// The arm's joints and frames (right-wing body axes, relative to the shoulder marker) for a
    /// chain and the global parameters.
    fn model(&self, c: &Arm, g: &[f64]) -> ([V3; 4], V3) {
        let lengths = [g[G_HUMERUS], g[G_FOREARM], self.manus];
        let ([e, w, m], n) = c.forward(lengths);
        // The shoulder joint sits at its marker minus the marker's offset (body axes).
        let s = self.shoulder_marker.map_or(V3::zeros(), |k| {
            -V3::new(
                g[self.joints[k].g],
                g[self.joints[k].g + 1],
                g[self.joints[k].g + 2],
            )
        });
        ([s, s + e, s + w, s + m], n)
    }

    fn residuals(&self, c: &Arm, g: &[f64], o: &Obs, robust: &[f64], out: &mut Vec<f64>) {
        out.clear();
        let model = self.model(c, g);
        for i in 0..o.joints.len() {
            out.extend(self.joint_residual(&model, g, o, robust, i));
        }
        for i in 0..o.feathers.len() {
            let (d, h) = self.feather_residual(&model, g, o, robust, i);
            out.push(d);
            out.extend(h);
        }
    }

    /// The residual of joint observation `i` of `o` (three rows) at the arm's `model`.
    fn joint_residual(
        &self,
        model: &([V3; 4], V3),
        g: &[f64],
        o: &Obs,
        robust: &[f64],
        i: usize,
    ) -> [f64; 3] {
        let r = joint_row(self.joint_prediction(model, g, o, i), o, robust, i);
        [r.x, r.y, r.z]
    }

    /// Where the arm's `model` puts joint observation `i`'s marker.
    fn joint_prediction(&self, model: &([V3; 4], V3), g: &[f64], o: &Obs, i: usize) -> V3 {
        let &([s, e, w, m], n) = model;
        let jm = &self.joints[o.joints[i].0];
        let off = V3::new(g[jm.g], g[jm.g + 1], g[jm.g + 2]);
        match jm.place {
            // The shoulder marker defines the origin: its residual is zero by construction.
            Placement::Body => s + off,
            Placement::Bone(b, at) => {
                let (a, z) = bone_ends(b, [s, e, w, m]);
                let x = (z - a).normalize();
                let nz = {
                    let q = n - x * n.dot(&x);
                    if q.norm() > 1e-12 { q.normalize() } else { n }
                };
                let y = nz.cross(&x);
                a + (z - a) * at + x * off.x + y * off.y + nz * off.z
            }
        }
    }

    /// A frame's residuals (as `residuals` makes them) into `r`, and their derivatives in the arm
    /// frame's turns about the body's x, y and z axes (`step_arm`'s first three unknowns) into
    /// the first three columns of `jt`, a row per residual (the other columns zero). Every joint,
    /// bone point and the arm plane's normal turn with the frame about the shoulder, so these
    /// are cross products of what the residuals are made of, where forward differences cost a
    /// residual evaluation each.
    fn rows_and_turns(
        &self,
        c: &Arm,
        g: &[f64],
        o: &Obs,
        robust: &[f64],
        r: &mut Vec<f64>,
        jt: &mut Vec<[f64; NP]>,
    ) {
        r.clear();
        jt.clear();
        let model = self.model(c, g);
        let ([s, ..], n) = model;
        let mut push = |value: f64, turn: V3| {
            r.push(value);
            jt.push([turn.x, turn.y, turn.z, 0.0, 0.0, 0.0]);
        };
        for i in 0..o.joints.len() {
            let (k, _, sd) = o.joints[i];
            let pred = self.joint_prediction(&model, g, o, i);
            let c = robust[i] / sd;
            // A marker on the body does not turn with the arm; one on a bone moves by
            // e_k x (pred - s), so row x of column k is (e_k x v)_x.
            let v = match self.joints[k].place {
                Placement::Body => V3::zeros(),
                Placement::Bone(..) => pred - s,
            };
            let d = joint_row(pred, o, robust, i);
            push(d.x, V3::new(0.0, v.z, -v.y) * c);
            push(d.y, V3::new(-v.z, 0.0, v.x) * c);
            push(d.z, V3::new(v.y, -v.x, 0.0) * c);
        }
        for i in 0..o.feathers.len() {
            let (k, p) = o.feathers[i];
            let fm = &self.feathers[k];
            let (a, z) = bone_ends(fm.bone, model.0);
            let ins = a + (z - a) * fm.at;
            let w = robust[o.joints.len() + i];
            let q = p - ins;
            let (dist, height) = self.feather_residual(&model, g, o, robust, i);
            // The insertion moves by e_k x (ins - s): the distance |q| by -e_k . ((ins - s) x q)/|q|,
            // the height q . n by e_k . (n x (p - s)).
            push(dist, -(ins - s).cross(&q) * (w / q.norm()));
            if let Some(h) = height {
                push(h, n.cross(&(p - s)) * w);
            }
        }
    }

    /// The residual of feather observation `i` of `o` at the arm's `model`: its distance row,
    /// and its height row for a feather on the forearm.
    fn feather_residual(
        &self,
        model: &([V3; 4], V3),
        g: &[f64],
        o: &Obs,
        robust: &[f64],
        i: usize,
    ) -> (f64, Option<f64>) {
        let &(joints, n) = model;
        let (k, p) = o.feathers[i];
        let fm = &self.feathers[k];
        let (a, z) = bone_ends(fm.bone, joints);
        let ins = a + (z - a) * fm.at;
        let w = robust[o.joints.len() + i];
        (
            ((p - ins).norm() - g[fm.g]) * w,
            fm.plane.map(|h| ((p - ins).dot(&n) - g[h]) * w),
        )
    }

    /// Squared residuals in SD units of each observation, for the Huber weights.
    fn scaled(&self, c: &Arm, g: &[f64], o: &Obs, feather_sd: f64) -> Vec<f64> {
        let ones = vec![1.0; o.joints.len() + o.feathers.len()];
        let mut r = Vec::new();
        self.residuals(c, g, o, &ones, &mut r);
        let mut out: Vec<f64> = r
            .chunks(3)
            .take(o.joints.len())
            .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
            .collect();
        let mut rest = r[3 * o.joints.len()..].iter();
        for &(k, _) in &o.feathers {
            let d = rest.next().copied().unwrap_or(0.0);
            let h = if self.feathers[k].plane.is_some() {
                rest.next().copied().unwrap_or(0.0)
            } else {
                0.0
            };
            out.push((d * d + h * h).sqrt() / feather_sd);
        }
        out
    }

    /// The global parameters a frame's residuals depend on, into `a`.
    fn active(&self, o: &Obs, a: &mut Vec<usize>) {
        a.clear();
        a.extend([G_HUMERUS, G_FOREARM]);
        if let Some(k) = self.shoulder_marker {
            a.extend(self.joints[k].g..self.joints[k].g + 3);
        }
        for &(k, _, _) in &o.joints {
            let g = self.joints[k].g;
            if !a.contains(&g) {
                a.extend(g..g + 3);
            }
        }
        for &(k, _) in &o.feathers {
            a.push(self.feathers[k].g);
            a.extend(self.feathers[k].plane);
        }
    }

    /// The take's answer for the global parameters `g`, with the `frames` they were solved with.
    fn fit(&self, frames: Vec<FramePose>, g: &[f64], iterations: usize) -> LsqFit {
        LsqFit {
            frames,
            lengths: [g[G_HUMERUS], g[G_FOREARM], self.manus],
            offsets: self
                .joints
                .iter()
                .map(|j| (j.landmark, j.place, V3::new(g[j.g], g[j.g + 1], g[j.g + 2])))
                .collect(),
            feather_distances: self.feathers.iter().map(|f| (f.landmark, g[f.g])).collect(),
            iterations,
        }
    }

    /// One frame's share of the normal equations at `arm` and `g`, made in `s.terms` (in the
    /// take-wide parameters too when `globals`); false when the frame has no residual or a
    /// non-finite one.
    fn frame_terms(
        &self,
        arm: &Arm,
        g: &[f64],
        o: &Obs,
        robust: &[f64],
        globals: bool,
        s: &mut Scratch,
    ) -> bool {
        self.rows_and_turns(arm, g, o, robust, &mut s.r0, &mut s.jt);
        if s.r0.is_empty() {
            return false;
        }
        if globals {
            self.active(o, &mut s.act);
        } else {
            s.act.clear();
        }
        self.jacobians(arm, g, o, robust, s);
        if s.r0
            .iter()
            .chain(s.jt.iter().flatten())
            .chain(s.jg.iter())
            .any(|v| !v.is_finite())
        {
            // A degenerate frame (markers on top of each other): the smoothness term
            // carries it.
            return false;
        }
        s.terms.make(&s.r0, &s.jt, &s.jg, &s.act, &mut s.nz);
        true
    }

    /// The Jacobians of a frame's residuals `s.r0` into `s.jt` (row by row, in the arm's `NP`
    /// unknowns; its turns' columns already made with the residuals, `rows_and_turns`) and `s.jg`
    /// (row-major, in the global parameters `s.act`).
    fn jacobians(&self, arm: &Arm, g: &[f64], o: &Obs, robust: &[f64], s: &mut Scratch) {
        let Scratch {
            r0,
            r1,
            jt,
            jg,
            gp,
            act,
            ..
        } = s;
        let h = 1e-7;
        // The angles by forward differences: the residuals are smooth, and three evaluations a
        // frame cost less than the algebra of analytic derivatives through the chain.
        for p in 3..NP {
            let t = step_arm(arm, p, h);
            self.residuals(&t, g, o, robust, r1);
            for (row, (a, b)) in jt.iter_mut().zip(r1.iter().zip(r0.iter())) {
                row[p] = (a - b) / h;
            }
        }
        let na = act.len();
        jg.clear();
        jg.resize(r0.len() * na, 0.0);
        gp.clear();
        gp.extend_from_slice(g);
        let model = self.model(arm, g);
        for (q, &k) in act.iter().enumerate() {
            gp[k] += h;
            match self.owner[k] {
                Owner::Model => {
                    self.residuals(arm, gp, o, robust, r1);
                    for (row, (a, b)) in r1.iter().zip(r0.iter()).enumerate() {
                        jg[row * na + q] = (a - b) / h;
                    }
                }
                // A marker's own offset or distance moves its own rows only: the others' forward
                // differences are exactly zero, so only its rows are evaluated again.
                Owner::Joint(j) => {
                    if let Some(i) = o.joints.iter().position(|x| x.0 == j) {
                        let r = self.joint_residual(&model, gp, o, robust, i);
                        for (c, v) in r.iter().enumerate() {
                            jg[(3 * i + c) * na + q] = (v - r0[3 * i + c]) / h;
                        }
                    }
                }
                Owner::Feather(f) => {
                    if let Some(i) = o.feathers.iter().position(|x| x.0 == f) {
                        // Its rows follow the joints' and the feathers' before it.
                        let row = 3 * o.joints.len()
                            + o.feathers[..i]
                                .iter()
                                .map(|x| 1 + usize::from(self.feathers[x.0].plane.is_some()))
                                .sum::<usize>();
                        let (d, p) = self.feather_residual(&model, gp, o, robust, i);
                        if k == self.feathers[f].g {
                            jg[row * na + q] = (d - r0[row]) / h;
                        } else if let Some(p) = p {
                            jg[(row + 1) * na + q] = (p - r0[row + 1]) / h;
                        }
                    }
                }
            }
            gp[k] = g[k];
        }
    }
}

/// The buffers a frame's normal-equation terms are made in, kept from frame to frame by a block
/// of frames: a frame's dozen vectors, allocated and freed each frame and step, were a tenth of a
/// long take's solve.
#[derive(Default)]
struct Scratch {
    r0: Vec<f64>,
    r1: Vec<f64>,
    jt: Vec<[f64; NP]>,
    jg: Vec<f64>,
    gp: Vec<f64>,
    act: Vec<usize>,
    nz: Vec<usize>,
    terms: FrameTerms,
}

/// Solves every frame that `init` (the analytic solve) fitted, together.
///
/// `markers` are in metres in the calibration frame, `lengths` are the marker-measured humerus,
/// forearm and manus (metres; the manus stays fixed), `trust` says whether the bone-length report
/// trusts a landmark's marker, `side` is the wing fitted, and `overrides` replaces a joint
/// marker's nominal offset and its prior SD (landmark, offset, SD per axis; right-wing bone or
/// body frame, metres). Frames `init` has no pose for, or whose shoulder cannot be placed, are
/// returned as `init` has them. A take of more than `opts.sample_frames` frames whose sample
/// puts the humerus or forearm beyond `LENGTH_BOUND` of its marker distance is solved on the
/// sample alone (the other frames `init`'s): `wing::fit` refuses such lengths and solves again
/// with the marker lengths. Err when a step's equations cannot be solved (for one, the
/// take-wide parameters are not determined) or the solve diverges.
#[allow(clippy::too_many_arguments)]
pub fn solve_lsq(
    rig: &Rig,
    markers: &Markers,
    body: &BodyFrame,
    lengths: [f64; 3],
    shoulder: &ShoulderModel,
    trust: &dyn Fn(&str) -> bool,
    side: Side,
    init: &[FramePose],
    opts: &LsqOptions,
    overrides: &[(&'static str, V3, V3)],
    progress: &dyn Progress,
) -> Result<LsqFit> {
    let take = Take {
        rig,
        markers,
        body,
        lengths,
        shoulder,
        trust,
        side,
        init,
        opts,
        overrides,
    };
    let Globals {
        joints,
        feathers,
        g0,
        prior_sd,
    } = take.globals();
    let shoulder_marker = joints.iter().position(|j| j.place == Placement::Body);
    let problem = Problem {
        joints: &joints,
        feathers: &feathers,
        manus: lengths[2],
        shoulder_marker,
        ng: g0.len(),
        owner: owners(&joints, &feathers, shoulder_marker, g0.len()),
    };
    let (frames, obs) = take.observations(&joints, &feathers);
    if frames.is_empty() {
        // The start is the answer: the nominal offsets and distances, the given lengths.
        return Ok(problem.fit(init.to_vec(), &g0, 0));
    }
    let ws = opts.acceleration_sd.recip() * body.fps() * body.fps();
    let limits = Limits::of(rig);
    let solver = |obs, frames: &[usize], g0, fixed| GaussNewton {
        problem: &problem,
        obs,
        linked: linked(frames),
        ws2: ws * ws,
        g0,
        prior_sd: &prior_sd,
        opts,
        limits,
        fixed,
    };
    // Counted in Gauss-Newton steps: the count jumps to the end when the solve converges early.
    if frames.len() <= opts.sample_frames.max(WINDOWS) {
        progress.start("fitting (least squares)", opts.iterations as u64);
        let arms = take.start(&problem, &g0, &frames, &limits);
        let solved = solver(&obs, &frames, &g0, false).run(arms, progress);
        progress.finish();
        let (arms, g, iterations) = solved?;
        return Ok(problem.fit(take.poses(&problem, &frames, &arms, &g), &g, iterations));
    }
    // A long take: the take-wide parameters from a sample of it, then every frame with them.
    let sample = sample_windows(frames.len(), opts.sample_frames);
    let sample_frames: Vec<usize> = sample.clone().map(|i| frames[i]).collect();
    let sample_obs: Vec<Obs> = sample.map(|i| obs[i].clone()).collect();
    progress.start(
        "fitting lengths and offsets (least squares)",
        opts.iterations as u64,
    );
    let arms = take.start(&problem, &g0, &sample_frames, &limits);
    let solved = solver(&sample_obs, &sample_frames, &g0, false).run(arms, progress);
    progress.finish();
    let (arms, g, sampled) = solved?;
    if [G_HUMERUS, G_FOREARM].iter().any(|&k| strays(g[k], g0[k])) {
        // Refused by the fit, which solves the take again with the marker lengths: its poses
        // are not worth the whole take's solve.
        return Ok(problem.fit(take.poses(&problem, &sample_frames, &arms, &g), &g, sampled));
    }
    progress.start("fitting (least squares)", opts.iterations as u64);
    let arms = take.start(&problem, &g, &frames, &limits);
    let solved = solver(&obs, &frames, &g, true).run(arms, progress);
    progress.finish();
    let (arms, _, iterations) = solved?;
    Ok(problem.fit(
        take.poses(&problem, &frames, &arms, &g),
        &g,
        sampled + iterations,
    ))
}

/// A take of more frames than this fits its take-wide parameters (lengths, marker offsets,
/// feather distances) on this many of them, in `WINDOWS` runs of consecutive frames spread over
/// the take, and then each frame's pose with those held: a frame's solve is then its own six
/// unknowns and its neighbours' smoothness, without the take-wide border that made each step of
/// a 200,000-frame take's solve (1.2 s) more than twice as dear as it is now (0.46 s). The
/// joints are as close to the truth either way: on a 20,000-frame independent take shoulder
/// 1.78 -> 1.70, elbow 1.08 -> 1.04, wrist 4.90 -> 4.92 mm RMS; the offsets, which the markers
/// tell only to about their prior's millimetre, come out differently enough to move a pose by
/// a millimetre or two (`fit_independent::a_long_take_fitted_from_a_sample_of_its_frames`).
pub const SAMPLE_FRAMES: usize = 8192;
const WINDOWS: usize = 16;

/// The indices, of `n` solved frames (more than `sample`), that fit the take-wide parameters:
/// `WINDOWS` runs of `sample / WINDOWS` consecutive indices, evenly spread from the first to
/// the last.
fn sample_windows(n: usize, sample: usize) -> impl Iterator<Item = usize> + Clone {
    let len = (sample / WINDOWS).max(1);
    (0..WINDOWS).flat_map(move |k| {
        let start = k * (n - len) / (WINDOWS - 1);
        start..start + len
    })
}

/// Per global parameter (`Take::globals`' order), which residuals it moves.
fn owners(
    joints: &[JointMarker],
    feathers: &[FeatherMarker],
    shoulder_marker: Option<usize>,
    ng: usize,
) -> Vec<Owner> {
    let mut owner = vec![Owner::Model; ng];
    for (k, j) in joints.iter().enumerate() {
        if Some(k) != shoulder_marker {
            owner[j.g..j.g + 3].fill(Owner::Joint(k));
        }
    }
    for (k, f) in feathers.iter().enumerate() {
        owner[f.g] = Owner::Feather(k);
        if let Some(h) = f.plane {
            owner[h] = Owner::Feather(k);
        }
    }
    owner
}

/// `solve_lsq`'s inputs, for the steps that set the problem up and read its answer back.
struct Take<'a> {
    rig: &'a Rig,
    markers: &'a Markers,
    body: &'a BodyFrame,
    lengths: [f64; 3],
    shoulder: &'a ShoulderModel,
    trust: &'a dyn Fn(&str) -> bool,
    side: Side,
    init: &'a [FramePose],
    opts: &'a LsqOptions,
    overrides: &'a [(&'static str, V3, V3)],
}

/// Joint observation `i`'s residual rows when its marker is predicted at `pred`: the miss in
/// the marker's SDs, robustly weighted.
fn joint_row(pred: V3, o: &Obs, robust: &[f64], i: usize) -> V3 {
    let (_, p, sd) = o.joints[i];
    (pred - p) * (robust[i] / sd)
}

/// The take-wide unknowns: their markers, start values and prior SDs.
struct Globals {
    joints: Vec<JointMarker>,
    feathers: Vec<FeatherMarker>,
    /// Start values, which the priors also hold the unknowns near.
    g0: Vec<f64>,
    prior_sd: Vec<f64>,
}

impl Take<'_> {
    fn mirror(&self, v: V3) -> V3 {
        mirror(self.side, v)
    }

    /// The shoulder's place in frame `f` (calibration frame), which the observations are taken
    /// about.
    fn origin_at(&self, f: usize) -> Option<V3> {
        match self.shoulder {
            ShoulderModel::Marker => self.markers.get(SHOULDER, f),
            _ => shoulder_at(self.shoulder, self.markers, self.body, f),
        }
    }

    /// The global parameters: lengths, then a 3-vector per joint marker, then a distance per
    /// feather marker (and a height above the arm plane for a forearm feather's).
    fn globals(&self) -> Globals {
        let (lengths, opts) = (self.lengths, self.opts);
        let mut g0: Vec<f64> = vec![lengths[0], lengths[1]];
        let mut prior_sd: Vec<f64> = vec![
            lengths[0] * opts.length_prior_fraction,
            lengths[1] * opts.length_prior_fraction,
        ];
        let mut joints: Vec<JointMarker> = Vec::new();
        let mut feathers: Vec<FeatherMarker> = Vec::new();
        for m in &self.rig.markers {
            let Some(l) = landmark_key(&m.landmark) else {
                continue;
            };
            if self.markers.count(l) == 0 || joints.iter().any(|j| j.landmark == l) {
                continue;
            }
            if let Some(place) = m.placement() {
                // A fitted shoulder centre replaces the shoulder marker.
                if place == Placement::Body && !matches!(self.shoulder, ShoulderModel::Marker) {
                    continue;
                }
                // The data's own estimate of an offset, where the fit has one, stands for the rig's.
                let (nominal, sd) = self.overrides.iter().find(|o| o.0 == l).map_or(
                    (
                        m.offset.vector(),
                        V3::repeat(m.offset_sd.unwrap_or(opts.offset_prior_sd_m)),
                    ),
                    |o| (o.1, o.2),
                );
                joints.push(JointMarker {
                    landmark: l,
                    place,
                    g: g0.len(),
                });
                g0.extend(nominal.iter());
                prior_sd.extend(sd.iter());
            } else if let Some(fname) = m.on.strip_prefix("feather:")
                && let Some(fe) = self.rig.feather(fname)
                && fe.bone != BoneName::Humerus
            {
                // Mid-shaft markers are named `_mid`; tips sit at the feather's length.
                let frac = if l.ends_with("_mid") { 0.5 } else { 1.0 };
                let nominal = fe.length * frac;
                feathers.push(FeatherMarker {
                    landmark: l,
                    bone: fe.bone,
                    at: fe.at,
                    g: g0.len(),
                    plane: (fe.bone == BoneName::Forearm).then_some(g0.len() + 1),
                });
                g0.push(nominal);
                // The distance a feather marker keeps is the data's, not the rig's: a loose prior.
                prior_sd.push(0.3 * nominal);
                if fe.bone == BoneName::Forearm {
                    g0.push(0.0);
                    prior_sd.push(0.3 * nominal);
                }
            }
        }
        Globals {
            joints,
            feathers,
            g0,
            prior_sd,
        }
    }

    /// Observations per frame, for the frames the analytic solve could start: the frames' indices
    /// and their observations, in frame order.
    fn observations(
        &self,
        joints: &[JointMarker],
        feathers: &[FeatherMarker],
    ) -> (Vec<usize>, Vec<Obs>) {
        let mut frames: Vec<usize> = Vec::new();
        let mut obs: Vec<Obs> = Vec::new();
        for f in 0..self.markers.n_frames {
            let (Some(o), Some(_)) = (self.origin_at(f), self.init[f].pose) else {
                continue;
            };
            let local = |p: V3| self.mirror(self.body.to_body(&(p - o)));
            let mut ob = Obs {
                joints: Vec::new(),
                feathers: Vec::new(),
            };
            for (k, j) in joints.iter().enumerate() {
                if j.place == Placement::Body {
                    continue;
                }
                if let Some(p) = self.markers.get(j.landmark, f) {
                    ob.joints.push((k, local(p), self.joint_sd(j.landmark, f)));
                }
            }
            for (k, fm) in feathers.iter().enumerate() {
                if let Some(p) = self.markers.get(fm.landmark, f) {
                    ob.feathers.push((k, local(p)));
                }
            }
            frames.push(f);
            obs.push(ob);
        }
        (frames, obs)
    }

    /// The SD of a joint marker's sample in frame `f`, metres.
    fn joint_sd(&self, landmark: &str, f: usize) -> f64 {
        let sd = if (self.trust)(landmark) {
            self.opts.marker_sd_m
        } else {
            self.opts.unreliable_sd_m
        };
        // A filled sample is the gap filler's guess, not a measurement: it keeps the
        // solve continuous through a gap but must not outvote the measured frames.
        if self.markers.provenance(landmark, f) == Provenance::Filled {
            sd * FILLED_SD_FACTOR
        } else {
            sd
        }
    }

    /// The start, about the shoulder as the nominal offset puts it: each frame's arm along its
    /// elbow and wrist markers (the analytic pose where it lacks one), its hand the analytic
    /// pose's, with the pronation unwrapped across frames.
    fn start(&self, problem: &Problem, g0: &[f64], frames: &[usize], limits: &Limits) -> Vec<Arm> {
        let s0 = problem.model(&REST, g0).0[0];
        // Each frame's elbow, wrist and manus tip about the shoulder. The directions come from
        // the elbow and wrist markers where the frame has both: the analytic IK holds the bones
        // at fixed lengths, and a wrist marker off its joint puts a nearly extended arm out of
        // their reach, which the IK makes straight (a 160-degree elbow read as 180) with its
        // plane the noise's. The hand's direction is the analytic pose's.
        let joints: Vec<Option<[V3; 3]>> = frames
            .iter()
            .map(|&f| {
                let p = self.init[f].pose?;
                let o = self.origin_at(f)?;
                let l = |q: V3| self.mirror(self.body.to_body(&(q - o))) - s0;
                let hand = l(p.manus_tip) - l(p.wrist);
                Some(
                    match (self.markers.get(ELBOW, f), self.markers.get(WRIST, f)) {
                        (Some(e), Some(w)) => [l(e), l(w), l(w) + hand],
                        _ => [l(p.elbow), l(p.wrist), l(p.manus_tip)],
                    },
                )
            })
            .collect();
        // A nearly straight arm's plane is the markers' noise: each frame takes its side from
        // the nearest frame whose elbow is bent enough to say it, not from its predecessor, so
        // that one frame read the wrong way does not turn over the frames after it.
        let bent: Vec<Option<V3>> = joints
            .iter()
            .map(|j| {
                let [e, w, _] = (*j)?;
                let (h, fd) = (e.normalize(), (w - e).normalize());
                let c = h.cross(&fd);
                (c.norm() > 1e-9 && (c.norm() > NEAR_STRAIGHT.sin() || h.dot(&fd) < 0.0))
                    .then(|| c.normalize())
            })
            .collect();
        let hints = nearest(&bent);
        let mut arms: Vec<Arm> = Vec::with_capacity(frames.len());
        for (j, hint) in joints.iter().zip(hints) {
            let prev = arms.last().copied();
            let a = match j {
                Some([e, w, m]) => {
                    let mut a = Arm::of(*e, *w, *m, hint.unwrap_or(V3::z()));
                    limits.clamp(&mut a);
                    a
                }
                None => prev.unwrap_or(REST),
            };
            let finite = a
                .frame
                .matrix()
                .iter()
                .chain([a.elbow, a.wrist, a.pronation].iter())
                .all(|v| v.is_finite());
            let mut a = if finite { a } else { prev.unwrap_or(REST) };
            if let Some(q) = prev {
                let tau = std::f64::consts::TAU;
                a.pronation -= tau * ((a.pronation - q.pronation) / tau).round();
            }
            arms.push(a);
        }
        arms
    }

    /// `init` with the solved frames' poses (calibration frame) and statuses put in.
    fn poses(
        &self,
        problem: &Problem,
        frames: &[usize],
        arms: &[Arm],
        g: &[f64],
    ) -> Vec<FramePose> {
        let mut out: Vec<FramePose> = self.init.to_vec();
        for (i, &f) in frames.iter().enumerate() {
            let Some(o) = self.origin_at(f) else { continue };
            let ([s, e, w, t], _) = problem.model(&arms[i], g);
            let world = |v: V3| o + self.body.from_body(&self.mirror(v));
            let pose = Pose {
                shoulder: world(s),
                elbow: world(e),
                wrist: world(w),
                manus_tip: world(t),
            };
            let fp = &mut out[f];
            // The analytic start's notes (a wrist moved into reach) do not apply to this pose.
            fp.note = None;
            fp.pose = Some(pose);
            fp.status = [JointStatus::Fitted; 4];
            // A hand no marker saw was only carried by the smoothness term (or held by its start).
            let hand_seen = self.markers.get(MANUS, f).is_some()
                || problem.feathers.iter().any(|fm| {
                    fm.bone == BoneName::Manus && self.markers.get(fm.landmark, f).is_some()
                });
            if !hand_seen {
                fp.status[3] = JointStatus::Unfitted;
            }
        }
        out
    }
}

/// How far short of straight the solve holds the elbow at most, radians (half a degree).
const KEEP_BENT: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// Per index, the value at the nearest index that has one (the earlier on a tie).
fn nearest(v: &[Option<V3>]) -> Vec<Option<V3>> {
    let mut before: Vec<Option<(usize, V3)>> = Vec::with_capacity(v.len());
    let mut last = None;
    for (i, x) in v.iter().enumerate() {
        if let Some(x) = x {
            last = Some((i, *x));
        }
        before.push(last);
    }
    let mut next: Option<(usize, V3)> = None;
    let mut out = vec![None; v.len()];
    for i in (0..v.len()).rev() {
        if let Some(x) = v[i] {
            next = Some((i, x));
        }
        out[i] = match (before[i], next) {
            (Some((a, x)), Some((b, y))) => Some(if i - a <= b - i { x } else { y }),
            (a, b) => a.or(b).map(|(_, x)| x),
        };
    }
    out
}

/// The rig's bounds on the elbow and the wrist, radians. The humerus is free (the arm frame is a
/// rotation), and the pronation is unbounded and unwrapped across frames, so that a turn through
/// +-180 degrees is no jump.
#[derive(Clone, Copy)]
struct Limits {
    elbow: [f64; 2],
    wrist: [f64; 2],
}

impl Limits {
    fn of(rig: &Rig) -> Limits {
        let [lo, hi] = rig.limits.elbow.map(f64::to_radians);
        Limits {
            // The poses keep only the joints, and a straight arm's joints say nothing of the
            // arm frame's side: held a little short of straight, the fit's side survives.
            elbow: [lo, hi.min(std::f64::consts::PI - KEEP_BENT)],
            wrist: rig.limits.wrist.map(f64::to_radians),
        }
    }

    fn clamp(&self, a: &mut Arm) {
        a.elbow = a.elbow.clamp(self.elbow[0], self.elbow[1]);
        a.wrist = a.wrist.clamp(self.wrist[0], self.wrist[1]);
    }
}

/// Smoothness links a frame with its neighbours only where the frames are consecutive.
fn linked(frames: &[usize]) -> Vec<bool> {
    let m = frames.len();
    (0..m)
        .map(|i| {
            i > 0 && i + 1 < m && frames[i - 1] + 1 == frames[i] && frames[i] + 1 == frames[i + 1]
        })
        .collect()
}

/// The robust Gauss-Newton solve over the observed frames (`obs`, one per arm).
struct GaussNewton<'a> {
    problem: &'a Problem<'a>,
    obs: &'a [Obs],
    /// Per frame, whether its second difference is a term.
    linked: Vec<bool>,
    /// The smoothness term's weight (its inverse SD in per-frame units, squared).
    ws2: f64,
    g0: &'a [f64],
    prior_sd: &'a [f64],
    opts: &'a LsqOptions,
    limits: Limits,
    /// Whether the take-wide parameters stay at `g0` (a long take's frames, once a sample of
    /// them has fitted those): each frame's unknowns alone, a band without a border.
    fixed: bool,
}

impl GaussNewton<'_> {
    /// Iterates from `arms` and the global start until a step is rejected or negligible, or
    /// `opts.iterations` are done: the arms, the global parameters and the iterations run. Err
    /// when a step cannot be solved or the answer is not finite.
    fn run(
        &self,
        mut arms: Vec<Arm>,
        progress: &dyn Progress,
    ) -> Result<(Vec<Arm>, Vec<f64>, usize)> {
        let mut g = self.g0.to_vec();
        let mut iterations = 0;
        let ng = self.problem.ng;
        let mut normal = Normal::new(arms.len(), if self.fixed { 0 } else { ng });
        for _ in 0..self.opts.iterations {
            iterations += 1;
            let (robust, before) = self.robust_weights(&arms, &g);
            self.normal_equations(&arms, &g, &robust, &mut normal);
            let (dtheta, dg) = normal.solve()?;
            let dg = if self.fixed { DVector::zeros(ng) } else { dg };
            let (accepted, alpha, gain) =
                self.line_search(&mut arms, &mut g, &robust, before, &dtheta, &dg);
            progress.advance(1);
            let step = dtheta
                .iter()
                .chain(dg.iter())
                .fold(0.0f64, |a, v| a.max(v.abs()))
                * alpha;
            if !accepted || step < NEGLIGIBLE_STEP || gain < CONVERGED_GAIN {
                break;
            }
            if gain < SETTLED_GAIN && self.strayed(&g) {
                break;
            }
        }
        if arms
            .iter()
            .flat_map(|a| [a.elbow, a.wrist, a.pronation, a.frame.matrix()[(0, 0)]])
            .chain(g.iter().copied())
            .any(|v| !v.is_finite())
        {
            return Err(Error::invalid("lsq: the solve diverged"));
        }
        Ok((arms, g, iterations))
    }

    /// Whether the humerus or forearm in `g` is more than `LENGTH_BOUND` off its start (the
    /// marker distance).
    fn strayed(&self, g: &[f64]) -> bool {
        [G_HUMERUS, G_FOREARM]
            .iter()
            .any(|&k| strays(g[k], self.g0[k]))
    }

    /// The robust cost: squared weighted residuals, smoothness and priors.
    fn cost(&self, arms: &[Arm], g: &[f64], robust: &[Vec<f64>]) -> f64 {
        let data: f64 = (0..arms.len())
            .into_par_iter()
            .map_init(Vec::new, |r, i| {
                self.problem
                    .residuals(&arms[i], g, &self.obs[i], &robust[i], r);
                r.iter().map(|v| v * v).sum::<f64>()
            })
            .sum();
        data + self.regular(arms, g)
    }

    /// The cost's smoothness and prior terms.
    fn regular(&self, arms: &[Arm], g: &[f64]) -> f64 {
        // The smoothness terms in parallel, summed in frame order.
        let smooth: Vec<f64> = (0..arms.len())
            .into_par_iter()
            .filter(|&i| self.linked[i])
            .map(|i| {
                second_difference(&arms[i - 1..=i + 1])
                    .iter()
                    .map(|d| d * d)
                    .sum::<f64>()
            })
            .collect();
        let mut c = 0.0;
        for s in smooth {
            c += self.ws2 * s;
        }
        c + g
            .iter()
            .zip(self.g0)
            .zip(self.prior_sd)
            .map(|((a, b), s)| ((a - b) / s).powi(2))
            .sum::<f64>()
    }

    /// Per frame and observation, the factor its residual is weighted by: Huber's, and for a
    /// feather marker its inverse SD too; and the cost at `arms` and `g` with these weights,
    /// from the same residuals (an observation's weighted square is its Huber weight squared
    /// times its squared size in SDs), where `cost` would evaluate them all again.
    fn robust_weights(&self, arms: &[Arm], g: &[f64]) -> (Vec<Vec<f64>>, f64) {
        let opts = self.opts;
        let huber = |s: f64| {
            if s <= opts.huber_k {
                1.0
            } else {
                (opts.huber_k / s).sqrt()
            }
        };
        let (weights, data): (Vec<Vec<f64>>, Vec<f64>) = (0..arms.len())
            .into_par_iter()
            .map(|i| {
                let o = &self.obs[i];
                let sc = self.problem.scaled(&arms[i], g, o, opts.feather_sd_m);
                let mut cost = 0.0;
                let w = sc
                    .iter()
                    .enumerate()
                    .map(|(k, &s)| {
                        let w = huber(s);
                        cost += (w * s).powi(2);
                        if k < o.joints.len() {
                            w
                        } else {
                            w / opts.feather_sd_m
                        }
                    })
                    .collect();
                (w, cost)
            })
            .unzip();
        let cost = data.iter().sum::<f64>() + self.regular(arms, g);
        (weights, cost)
    }

    /// The damped normal equations of one step at `arms` and `g`.
    ///
    /// Assembles them in `nq` (`Normal::new` of the frames and globals), overwriting the last
    /// step's: the same storage every step, so that a long take's system is not allocated and
    /// faulted in again each time.
    fn normal_equations(&self, arms: &[Arm], g: &[f64], robust: &[Vec<f64>], nq: &mut Normal) {
        let m = arms.len();
        // Without the take-wide unknowns (`fixed`) the border has no columns.
        let ng = nq.ng;
        nq.clear();
        // Each frame's normal-equation terms, in parallel: the frames' Jacobians are independent.
        // Fixed blocks of frames write their rows of the border and the gradient in place and
        // sum their products with the globals, which are added in block order after, so that
        // the sums are the same on any number of threads; the frames' band blocks are added
        // after too (the band's rows are its own). A wave of blocks at a time, so that the band
        // blocks waiting to be added are a bounded part of a long take's.
        const FRAMES: usize = 256;
        const WAVE: usize = 64;
        for w in 0..m.div_ceil(WAVE * FRAMES) {
            let frames = w * WAVE * FRAMES..((w + 1) * WAVE * FRAMES).min(m);
            let border = &mut nq.border[frames.start * NP * ng..frames.end * NP * ng];
            let gt = &mut nq.gt[frames.start * NP..frames.end * NP];
            // Each block's rows of the border (none without the globals).
            let borders: Vec<&mut [f64]> = if ng == 0 {
                (0..frames.len().div_ceil(FRAMES))
                    .map(|_| Default::default())
                    .collect()
            } else {
                border.chunks_mut(FRAMES * NP * ng).collect()
            };
            let blocks: Vec<FrameBlock> = borders
                .into_par_iter()
                .zip(gt.par_chunks_mut(FRAMES * NP))
                .enumerate()
                .map(|(c, (border, gt))| {
                    let first = frames.start + c * FRAMES;
                    let mut ata = Vec::with_capacity(FRAMES);
                    let mut cc = DMatrix::<f64>::zeros(ng, ng);
                    let mut gg = DVector::<f64>::zeros(ng);
                    let mut scratch = Scratch::default();
                    for (j, gt) in gt.chunks_exact_mut(NP).enumerate() {
                        let i = first + j;
                        if !self.problem.frame_terms(
                            &arms[i],
                            g,
                            &self.obs[i],
                            &robust[i],
                            !self.fixed,
                            &mut scratch,
                        ) {
                            continue;
                        }
                        let t = &scratch.terms;
                        let border = &mut border[j * NP * ng..(j + 1) * NP * ng];
                        t.add_to(border, gt, &scratch.act, &mut cc, &mut gg);
                        ata.push((i, t.ata));
                    }
                    FrameBlock { ata, cc, gg }
                })
                .collect();
            for FrameBlock { ata, cc, gg } in blocks {
                for (i, ata) in ata {
                    for a in 0..NP {
                        for b in a..NP {
                            nq.band.add(i * NP + a, i * NP + b, ata[a][b]);
                        }
                    }
                }
                nq.cc += cc;
                nq.gg += gg;
            }
        }
        self.add_smoothness(arms, nq);
        for k in 0..ng {
            let w = self.prior_sd[k].powi(-2);
            nq.cc[(k, k)] += w;
            nq.gg[k] -= (g[k] - self.g0[k]) * w;
        }
        // A little damping keeps steps sane where a frame's markers barely constrain an angle.
        for j in 0..m * NP {
            nq.band.add(j, j, 1e-6);
        }
    }

    /// The second differences' terms. The second difference is linear in the angles; for the
    /// frames it is the change of the frame-to-frame rotation, whose derivative in each frame's
    /// rotation step is +-1 to first order: the same band as for angles.
    fn add_smoothness(&self, arms: &[Arm], nq: &mut Normal) {
        let ws2 = self.ws2;
        // The second differences in parallel (each a few rotations), added in frame order.
        let linked: Vec<(usize, [f64; NP])> = (0..arms.len())
            .into_par_iter()
            .filter(|&i| self.linked[i])
            .map(|i| (i, second_difference(&arms[i - 1..=i + 1])))
            .collect();
        for (i, dd) in linked {
            let idx = [i - 1, i, i + 1];
            let coef = [1.0, -2.0, 1.0];
            for p in 0..NP {
                let d = dd[p];
                for a in 0..3 {
                    nq.gt[idx[a] * NP + p] -= ws2 * coef[a] * d;
                    for b in a..3 {
                        nq.band
                            .add(idx[a] * NP + p, idx[b] * NP + p, ws2 * coef[a] * coef[b]);
                    }
                }
            }
        }
    }

    /// Backtracks along the step on the same robust weights (a projected Gauss-Newton step can
    /// overshoot), halving it up to five times. Moves `arms` and `g` to the first point no costlier
    /// than the start (whose cost is `before`): whether one was found, the fraction of the step
    /// taken, and the fraction of the cost the move saved (0 when none was found).
    fn line_search(
        &self,
        arms: &mut Vec<Arm>,
        g: &mut Vec<f64>,
        robust: &[Vec<f64>],
        before: f64,
        dtheta: &[f64],
        dg: &DVector<f64>,
    ) -> (bool, f64, f64) {
        let m = arms.len();
        let mut alpha = 1.0;
        for _ in 0..5 {
            let t2: Vec<Arm> = (0..m)
                .into_par_iter()
                .map(|i| {
                    let mut a = apply(&arms[i], &dtheta[i * NP..(i + 1) * NP], alpha);
                    self.limits.clamp(&mut a);
                    a
                })
                .collect();
            let g2: Vec<f64> = g
                .iter()
                .enumerate()
                .map(|(k, v)| v + alpha * dg[k])
                .collect();
            let after = self.cost(&t2, &g2, robust);
            if after <= before {
                *arms = t2;
                *g = g2;
                return (
                    true,
                    alpha,
                    (before - after) / before.max(f64::MIN_POSITIVE),
                );
            }
            alpha *= 0.5;
        }
        (false, alpha, 0.0)
    }
}

/// A block of frames' share of the normal equations: each frame's band block (frame, block),
/// and the block's sums of the globals' products and gradient.
struct FrameBlock {
    ata: Vec<(usize, [[f64; NP]; NP])>,
    cc: DMatrix<f64>,
    gg: DVector<f64>,
}

/// The normal equations of one Gauss-Newton step, in the per-frame unknowns (the band, `NP` a
/// frame) and the `ng` take-wide ones (`cc`), coupled by the border.
struct Normal {
    band: Band,
    /// Row-major: (i*NP + a) * ng + j.
    border: Vec<f64>,
    cc: DMatrix<f64>,
    gt: Vec<f64>,
    gg: DVector<f64>,
    ng: usize,
}

impl Normal {
    /// Zero equations for `m` frames and `ng` globals.
    fn new(m: usize, ng: usize) -> Normal {
        Normal {
            // A frame's block couples with the same unknown two frames on (the second
            // differences) and no further, so the band is two frames wide.
            band: Band::new(m * NP, 2 * NP),
            border: vec![0.0; m * NP * ng],
            cc: DMatrix::<f64>::zeros(ng, ng),
            gt: vec![0.0; m * NP],
            gg: DVector::<f64>::zeros(ng),
            ng,
        }
    }

    /// Back to zero equations, keeping the storage.
    fn clear(&mut self) {
        self.band.clear();
        self.border.fill(0.0);
        self.cc.fill(0.0);
        self.gt.fill(0.0);
        self.gg.fill(0.0);
    }

    /// The step: the per-frame unknowns' (frame-major) and the take-wide ones'.
    fn solve(&mut self) -> Result<(Vec<f64>, DVector<f64>)> {
        let ng = self.ng;
        if ng == 0 {
            // A long take's every frame with the take-wide unknowns held: the band alone, in
            // halves on two threads.
            let mut dtheta = self.gt.clone();
            self.band.solve_in_halves(&mut dtheta)?;
            return Ok((dtheta, DVector::zeros(0)));
        }
        self.band.factor_in_place()?;
        let chol = &self.band;
        // Schur complement of the band: (C - B^T A^-1 B) dg = gg - B^T A^-1 gt. With
        // A = L D L^T and Y = L^-1 B, B^T A^-1 B = Y^T D^-1 Y: one forward pass over the border,
        // in place, where solving A against each of its columns took a forward and a backward
        // pass per column and two more copies of the border.
        let y = &mut self.border;
        chol.forward(y, ng);
        let y0 = &mut self.gt;
        chol.forward(y0, 1);
        let (y, y0) = (&*y, &*y0);
        // Y^T D^-1 [Y y0], summed over fixed blocks of rows in parallel and the blocks' sums
        // added in order, so that the step is the same on any number of threads.
        const ROWS: usize = 4096;
        let blocks: Vec<(Vec<f64>, Vec<f64>)> = y
            .par_chunks(ROWS * ng)
            .zip(y0.par_chunks(ROWS))
            .enumerate()
            .map(|(c, (yb, y0b))| {
                let mut yy = vec![0.0; ng * ng];
                let mut yr = vec![0.0; ng];
                for (j, (row, &r)) in yb.chunks_exact(ng).zip(y0b).enumerate() {
                    let d = chol.pivot(c * ROWS + j);
                    for (a, &ya) in row.iter().enumerate() {
                        let t = ya / d;
                        yr[a] += t * r;
                        for (acc, &yb) in yy[a * ng + a..(a + 1) * ng].iter_mut().zip(&row[a..]) {
                            *acc += t * yb;
                        }
                    }
                }
                (yy, yr)
            })
            .collect();
        let mut schur = self.cc.clone();
        let mut rhs = self.gg.clone();
        for (yy, yr) in &blocks {
            for a in 0..ng {
                for b in a..ng {
                    schur[(a, b)] -= yy[a * ng + b];
                }
                rhs[a] -= yr[a];
            }
        }
        for a in 0..ng {
            for b in 0..a {
                schur[(a, b)] = schur[(b, a)];
            }
        }
        let dg = schur
            .clone()
            .cholesky()
            .map(|c| c.solve(&rhs))
            .or_else(|| schur.lu().solve(&rhs))
            .ok_or_else(|| Error::invalid("lsq: the take-wide parameters are not determined"))?;
        // dtheta = A^-1 (gt - B dg) = (L^T)^-1 D^-1 (y0 - Y dg).
        let mut dtheta: Vec<f64> = y
            .chunks_exact(ng)
            .zip(y0)
            .map(|(row, r)| r - row.iter().zip(dg.iter()).map(|(a, b)| a * b).sum::<f64>())
            .collect();
        chol.back(&mut dtheta);
        Ok((dtheta, dg))
    }
}

/// One frame's share of the normal equations: its block of the band, its gradient, and its
/// products with the take-wide parameters it touches (its `act`, kept beside it in `Scratch`).
#[derive(Default)]
struct FrameTerms {
    ata: [[f64; NP]; NP],
    gt: [f64; NP],
    /// Per active global, its column against the frame's `NP` unknowns.
    border: Vec<[f64; NP]>,
    cc: Vec<f64>,
    gg: Vec<f64>,
}

impl FrameTerms {
    /// Adds the frame's share but its band block: to its rows of the border (`NP` rows of the
    /// `ng` globals) and of the gradient, and to the globals' products and gradient; `act` the
    /// globals it was made in.
    fn add_to(
        &self,
        border: &mut [f64],
        gt: &mut [f64],
        act: &[usize],
        cc: &mut DMatrix<f64>,
        gg: &mut DVector<f64>,
    ) {
        let ng = gg.len();
        let na = act.len();
        for a in 0..NP {
            gt[a] += self.gt[a];
        }
        for (qa, &ka) in act.iter().enumerate() {
            for a in 0..NP {
                border[a * ng + ka] += self.border[qa][a];
            }
            for (qb, &kb) in act.iter().enumerate() {
                cc[(ka, kb)] += self.cc[qa * na + qb];
            }
            gg[ka] += self.gg[qa];
        }
    }

    /// Made again from a frame's residuals `r0` and Jacobians (`jt` in its arm, `jg` row-major
    /// in the globals `act`); `nz` is scratch.
    fn make(
        &mut self,
        r0: &[f64],
        jt: &[[f64; NP]],
        jg: &[f64],
        act: &[usize],
        nz: &mut Vec<usize>,
    ) {
        let na = act.len();
        let t = self;
        t.ata = [[0.0; NP]; NP];
        t.gt = [0.0; NP];
        t.border.clear();
        t.border.resize(na, [0.0; NP]);
        t.cc.clear();
        t.cc.resize(na * na, 0.0);
        t.gg.clear();
        t.gg.resize(na, 0.0);
        for a in 0..NP {
            for b in a..NP {
                t.ata[a][b] = jt.iter().map(|row| row[a] * row[b]).sum();
            }
            t.gt[a] = -jt.iter().zip(r0).map(|(row, r)| row[a] * r).sum::<f64>();
        }
        // A row of `jg` is zero but in the globals that move it (the lengths, the shoulder's
        // offset and its own marker's), so the products with the global parameters are summed
        // over the non-zero entries only: a quarter of them or fewer.
        for ((rt, rg), r) in jt.iter().zip(jg.chunks_exact(na.max(1))).zip(r0) {
            nz.clear();
            nz.extend((0..na).filter(|&q| rg[q] != 0.0));
            for &qa in nz.iter() {
                for a in 0..NP {
                    t.border[qa][a] += rt[a] * rg[qa];
                }
                for &qb in nz.iter() {
                    t.cc[qa * na + qb] += rg[qa] * rg[qb];
                }
                t.gg[qa] -= rg[qa] * r;
            }
        }
    }
}

/// An arm for a frame without a start: spread to the side, elbow and wrist half bent.
const REST: Arm = Arm {
    frame: nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
        0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    )),
    elbow: 2.0,
    wrist: 2.5,
    pronation: 0.0,
};

/// The arm stepped by `h` in parameter `p`: 0-2 a rotation about a world (body) axis, then the
/// elbow, the wrist and the pronation.
fn step_arm(a: &Arm, p: usize, h: f64) -> Arm {
    let mut b = *a;
    match p {
        0..=2 => {
            let mut v = V3::zeros();
            v[p] = h;
            b.frame = nalgebra::Rotation3::new(v) * a.frame;
        }
        3 => b.elbow += h,
        4 => b.wrist += h,
        _ => b.pronation += h,
    }
    b
}

/// The arm after a Gauss-Newton step (a fraction `alpha` of it).
fn apply(a: &Arm, d: &[f64], alpha: f64) -> Arm {
    Arm {
        frame: nalgebra::Rotation3::new(V3::new(d[0], d[1], d[2]) * alpha) * a.frame,
        elbow: a.elbow + alpha * d[3],
        wrist: a.wrist + alpha * d[4],
        pronation: a.pronation + alpha * d[5],
    }
}

/// Second differences over three consecutive arms: the change of the frame-to-frame rotation
/// (a rotation vector, body axes), then those of the elbow, wrist and pronation.
fn second_difference(a: &[Arm]) -> [f64; NP] {
    let w0 = (a[1].frame * a[0].frame.inverse()).scaled_axis();
    let w1 = (a[2].frame * a[1].frame.inverse()).scaled_axis();
    let d = w1 - w0;
    [
        d.x,
        d.y,
        d.z,
        a[0].elbow - 2.0 * a[1].elbow + a[2].elbow,
        a[0].wrist - 2.0 * a[1].wrist + a[2].wrist,
        a[0].pronation - 2.0 * a[1].pronation + a[2].pronation,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_takes_the_closer_neighbour_and_the_earlier_on_a_tie() {
        let (a, b) = (Some(V3::x()), Some(V3::y()));
        let got = nearest(&[None, a, None, None, None, b, None]);
        assert_eq!(got, vec![a, a, a, a, b, b, b]);
        assert_eq!(nearest(&[None, None]), vec![None, None]);
    }

    #[test]
    fn the_frames_turns_are_differentiated_as_differences_find_them() {
        // A shoulder marker, markers on the humerus, forearm and manus off their bones, a
        // primary's and a secondary's (with its height) marker, noisy observations of them all.
        let joints = [
            (SHOULDER, Placement::Body),
            (ELBOW, Placement::Bone(BoneName::Humerus, 1.0)),
            (WRIST, Placement::Bone(BoneName::Forearm, 1.0)),
            (MANUS, Placement::Bone(BoneName::Manus, 0.7)),
        ]
        .iter()
        .enumerate()
        .map(|(k, &(landmark, place))| JointMarker {
            landmark,
            place,
            g: 2 + 3 * k,
        })
        .collect::<Vec<_>>();
        let feathers = [
            FeatherMarker {
                landmark: "p9_tip",
                bone: BoneName::Manus,
                at: 0.9,
                g: 14,
                plane: None,
            },
            FeatherMarker {
                landmark: "s2_tip",
                bone: BoneName::Forearm,
                at: 0.3,
                g: 15,
                plane: Some(16),
            },
        ];
        let g = [
            0.028, 0.031, 0.001, -0.002, 0.0005, 0.002, 0.001, -0.001, -0.001, 0.002, 0.001,
            0.0015, -0.002, 0.001, 0.07, 0.05, 0.004,
        ];
        let problem = Problem {
            joints: &joints,
            feathers: &feathers,
            manus: 0.019,
            shoulder_marker: Some(0),
            ng: g.len(),
            owner: owners(&joints, &feathers, Some(0), g.len()),
        };
        let arm = Arm {
            frame: nalgebra::Rotation3::from_euler_angles(0.3, -0.5, 1.1),
            elbow: 1.9,
            wrist: 2.4,
            pronation: 0.4,
        };
        let model = problem.model(&arm, &g);
        let jitter = |v: V3, k: f64| v + V3::new(0.002, -0.001, 0.0015) * k;
        let obs = Obs {
            joints: (1..4)
                .map(|k| {
                    let o = Obs {
                        joints: vec![(k, V3::zeros(), 1.0)],
                        feathers: vec![],
                    };
                    let p = problem.joint_prediction(&model, &g, &o, 0);
                    (k, jitter(p, k as f64), 0.001)
                })
                .collect(),
            feathers: vec![
                (0, jitter(model.0[3] + V3::new(0.01, -0.06, 0.01), 1.0)),
                (1, jitter(model.0[1] + V3::new(-0.04, -0.03, 0.005), -1.0)),
            ],
        };
        let robust = [1.0, 0.8, 0.6, 200.0, 150.0];
        let mut r0 = Vec::new();
        problem.residuals(&arm, &g, &obs, &robust, &mut r0);
        assert_eq!(r0.len(), 12);
        let (mut rows, mut jt) = (Vec::new(), Vec::new());
        problem.rows_and_turns(&arm, &g, &obs, &robust, &mut rows, &mut jt);
        assert_eq!(rows, r0, "the residuals as `residuals` makes them");
        let h = 1e-7;
        let mut r1 = Vec::new();
        for p in 0..3 {
            problem.residuals(&step_arm(&arm, p, h), &g, &obs, &robust, &mut r1);
            for (row, (a, b)) in r1.iter().zip(&r0).enumerate() {
                let fd = (a - b) / h;
                assert!(
                    (jt[row][p] - fd).abs() <= 1e-4 * fd.abs().max(1.0),
                    "row {row}, turn {p}: {} against {fd} by differences",
                    jt[row][p]
                );
            }
        }
    }
}
