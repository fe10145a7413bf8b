//! The fitting pipeline: capture markers -> body frame -> bone lengths -> pose per frame ->
//! feathers, kinematics, marker mesh and wingbeats, with a report that says how good each part is.
//! It owns the order of the steps and the report; each step is its own module's, and no wing
//! module imports this one. It writes no file: `pipeline` lays the results out with
//! `formats::fit_dir`, and the binary writes them.

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::Serialize;

use crate::V3;
use crate::capture::tracks::Provenance;
use crate::error::{Error, Result};
use crate::progress::Progress;
use crate::session::Solver;
use crate::wing::MIN_FRAMES;
use crate::wing::body::BodyFrame;
use crate::wing::bones::{BoneReport, bone_lengths};
use crate::wing::carry::carry;
use crate::wing::feathers::{FeatherPlan, control_points, feather_tips, insertion};
use crate::wing::kinematics::{Angles, angles};
use crate::wing::landmark::{ELBOW, HIP, S2_TIP, SHOULDER, WRIST, landmark_key};
use crate::wing::lsq::{LENGTH_BOUND, LsqOptions, SAMPLE_FRAMES, solve_lsq, strays};
use crate::wing::marker_mesh::{VERTICES, area_and_span};
use crate::wing::markers::Markers;
use crate::wing::outliers::{Outlier, impossible_samples};
use crate::wing::pose::{
    FramePose, JOINTS, JointStatus, ShoulderModel, correct_offsets, solve_analytic,
};
use crate::wing::residuals::{MarkerResidual, marker_residuals};
use crate::wing::rig::{BoneName, Placement, Rig, SHOULDER_POINT, Side};
use crate::wing::shoulder::{ShoulderCheck, ShoulderOffset, shoulder_model, shoulder_offset};
use crate::wing::wingbeat::{WingbeatSummary, cycle_statistics, wingbeats};

/// How to fit a take: the solver, the wing's side and what the session adds. `FitOptions::new`
/// gives the defaults for the rest.
#[derive(Debug, Clone)]
pub struct FitOptions {
    /// `Analytic`: two-bone IK per frame. `Lsq`: least squares over the whole take, started from
    /// the analytic poses (which are kept, with a warning, if it fails).
    pub solver: Solver,
    /// The side of the wing in the capture (the rig's side, or the other one when mirrored).
    pub side: Side,
    /// The bird's forward axis when the session gives it (`[body] forward`), calibration axes.
    pub forward: Option<V3>,
    /// Longest run of frames (or of a hand's frames) carried across between fitted ones.
    pub max_gap: usize,
    /// Each landmark's reconstruction noise, metres, when the capture says it.
    pub noise_m: BTreeMap<&'static str, f64>,
    /// `lsq` on a take of more frames than this fits the lengths and marker offsets on this
    /// many of them (spread over the take), then every frame's pose with those held
    /// (`lsq::SAMPLE_FRAMES` unless a test asks for a shorter take to be solved so).
    pub lsq_sample_frames: usize,
}

impl FitOptions {
    /// The given solver and side, no forward axis (the body frame finds one), gaps of up to 30
    /// frames carried, and no noise figures (the residual warnings then use their margin alone).
    pub fn new(solver: Solver, side: Side) -> FitOptions {
        FitOptions {
            solver,
            side,
            forward: None,
            max_gap: 30,
            noise_m: BTreeMap::new(),
            lsq_sample_frames: SAMPLE_FRAMES,
        }
    }
}

/// A fitted take. Per-frame vectors have one entry per capture frame (`Markers::n_frames`,
/// indexed from 0); positions are metres in the calibration frame.
pub struct FitResult {
    /// The capture's frame rate, frames per second, as given to `fit`.
    pub fps: f64,
    /// The solver asked for (`warnings` says when `lsq` failed and the analytic poses were kept).
    pub solver: Solver,
    /// The side of the wing in the capture.
    pub side: Side,
    /// The body frame the poses, angles and frozen view are expressed in.
    pub body: BodyFrame,
    /// Bone-length statistics from the joint-marker distances, and which markers look unreliable.
    pub bones: BoneReport,
    /// The lengths the poses were fitted with, metres: humerus, forearm, manus (lsq's estimates
    /// with `lsq`, else the measured ones).
    pub lengths: [f64; 3],
    /// Where the shoulder joint comes from: its marker, or a centre fitted about the body.
    pub shoulder: ShoulderModel,
    /// The centre of rotation fitted to the elbow's path about the body, when the shoulder marker
    /// was missing or looked unreliable and a sphere could be fitted; its `used` says whether
    /// the fit took it. None otherwise.
    pub shoulder_check: Option<ShoulderCheck>,
    /// The shoulder joint's place from its marker (the elbow marker's rotation centre), when
    /// enough frames see both markers; its `used` says whether the fit took it.
    pub shoulder_offset: Option<ShoulderOffset>,
    /// Per frame: the pose (None when unfitted, never with non-finite joints), each joint's
    /// status, and a note on why it is unfitted or what was adjusted.
    pub frames: Vec<FramePose>,
    /// Per frame: the feather tips in rig order, metres; None when the frame or its hand is
    /// unfitted, or a curve landmark is missing.
    pub feathers: Vec<Option<Vec<V3>>>,
    /// Per frame: the interremigial curve's length, metres, where `feathers` is Some.
    pub curve_length: Vec<Option<f64>>,
    /// Per frame: joint angles, degrees; None when the frame is unfitted, with `wrist_deg` NaN
    /// when only the hand is.
    pub angles: Vec<Option<Angles>>,
    /// Per frame: the study's marker mesh as (area m^2, semi-span m); None when one of its eight
    /// markers is missing. From the markers alone, so also in unfitted frames.
    pub mesh: Vec<Option<(f64, f64)>>,
    /// Wingbeat cycles and rates, timed from the wrist marker's height in the frozen view.
    pub wingbeats: WingbeatSummary,
    /// How far each marker the rig places is from its fitted place.
    pub marker_residuals: Vec<MarkerResidual>,
    /// Frames carried across a gap from their fitted neighbours (status `Carried`).
    pub carried_frames: usize,
    /// Per feather (rig order): the rig's length and the one the fit used.
    pub feather_lengths: Vec<FeatherLength>,
    /// Marker samples left out of the fit because no wing could make them (`outliers`).
    pub outliers: Vec<Outlier>,
    /// What the fit noticed but did not stop for, one sentence each, in the order found.
    pub warnings: Vec<String>,
}

/// A feather's length: the rig's, and the one the fit used (measured from its tip marker for a
/// marked feather; scaled like its marked neighbours otherwise).
#[derive(Debug, Clone, Serialize)]
pub struct FeatherLength {
    /// The feather's name in the rig.
    pub feather: String,
    /// The rig's length, metres.
    pub rig_m: f64,
    /// The length the fit used, metres.
    pub used_m: f64,
    /// Whether `used_m` was measured from the feather's own tip marker.
    pub measured: bool,
}

/// The feathers' plan for this take: each marked feather's length is the median distance from its
/// insertion to its tip marker over the fitted frames (a real feather is not the rig's), and the
/// others are scaled by the ratio of their nearest marked neighbours, interpolated along the wing.
/// `arm_ratio` (the fitted arm over the rig's) scales every feather when none is marked: a rig
/// of a smaller bird would otherwise draw a larger one's wing with its own, shorter feathers.
fn feather_plan(rig: &Rig, markers: &Markers, frames: &[FramePose], arm_ratio: f64) -> FeatherPlan {
    let mut plan = FeatherPlan::of_rig(rig);
    let mut ratios: Vec<(usize, f64)> = Vec::new();
    plan.marked.retain(|&(fi, ci)| {
        let fe = &rig.feathers[fi];
        let l = rig.curve.control[ci].as_str();
        let mut d: Vec<f64> = frames
            .iter()
            .enumerate()
            .filter(|(_, fr)| fr.status[3] != JointStatus::Unfitted)
            .filter_map(|(f, fr)| {
                let p = fr.pose?;
                Some((markers.get(l, f)? - insertion(&p, fe.bone, fe.at)).norm())
            })
            .collect();
        if d.len() < MIN_FRAMES {
            return false;
        }
        d.sort_by(f64::total_cmp);
        ratios.push((fi, d[d.len() / 2] / fe.length));
        true
    });
    if ratios.is_empty() {
        plan.lengths.iter_mut().for_each(|l| *l *= arm_ratio);
        return plan;
    }
    for (i, len) in plan.lengths.iter_mut().enumerate() {
        let k = ratios.partition_point(|r| r.0 <= i);
        let r = match (k.checked_sub(1).map(|j| ratios[j]), ratios.get(k)) {
            (Some((i0, r0)), Some(&(i1, r1))) => {
                r0 + (r1 - r0) * (i - i0) as f64 / (i1 - i0) as f64
            }
            (Some((_, r0)), None) => r0,
            (None, Some(&(_, r1))) => r1,
            (None, None) => 1.0,
        };
        *len *= r;
    }
    plan
}

#[derive(Default)]
struct PerFrame {
    feathers: Option<Vec<V3>>,
    curve_length: Option<f64>,
    angles: Option<Angles>,
    mesh: Option<(f64, f64)>,
}

/// The landmarks the fit cannot do without, with what each is for. Missing curve landmarks only
/// leave the feathers unfitted: the returned warnings say so.
fn check_landmarks(rig: &Rig, m: &Markers) -> Result<Vec<String>> {
    let has = |l: &str| m.count(l) > 0;
    let mut missing = Vec::new();
    for (l, why) in [(WRIST, "the end of the two-bone chain")] {
        if !has(l) {
            missing.push(format!("`{l}` ({why})"));
        }
    }
    if !(has(SHOULDER) || (has(ELBOW) && has(HIP))) {
        missing.push("`shoulder`, or `elbow` and `hip` (a shoulder centre fitted from the elbow path about the body)".into());
    }
    if !has(ELBOW) && !has(S2_TIP) {
        missing.push("`elbow` or `s2_tip` (the elbow's swivel)".into());
    }
    let no_curve: Vec<&str> = rig
        .curve
        .control
        .iter()
        .filter(|c| *c != SHOULDER_POINT && !has(c))
        .map(String::as_str)
        .collect();
    let mut warnings = Vec::new();
    if !no_curve.is_empty() {
        warnings.push(format!(
            "feathers not fitted: the interremigial curve needs the landmarks {}",
            no_curve.join(", ")
        ));
    }
    if missing.is_empty() {
        return Ok(warnings);
    }
    let have: Vec<&str> = m.landmarks().filter(|l| has(l)).collect();
    Err(Error::invalid(format!(
        "the capture lacks landmarks the rig needs: {}. It has: {}. Map capture points to these landmarks in the session's [markers] table.",
        missing.join("; "),
        if have.is_empty() {
            "none".to_owned()
        } else {
            have.join(", ")
        }
    )))
}

/// Fits the wing rig to one take's markers: the main entry point of the wing fit.
///
/// Takes the rig as loaded (`Rig::load`), the capture's markers by landmark (metres, calibration
/// frame), `up` (the calibration frame's up axis, a unit vector), `fps` (the capture's frame rate,
/// frames per second) and the options; `opts.side` is the side of the wing in the capture, and
/// the rig's right-wing offsets are mirrored for a left one.
///
/// The steps, in order: check that the capture has the landmarks the fit needs; fit the body
/// frame (a bird that holds station gets a reference smoothed over a wingbeat); measure the bones
/// from the joint-marker distances; time the wingbeats from the wrist's height; place the
/// shoulder joint; solve the pose of every frame the markers allow (`opts.solver`); carry frames
/// and hands across gaps of at most `opts.max_gap` frames; then per frame the feathers, joint
/// angles and marker mesh, and the residual of every marker the rig places.
///
/// Returns a `FitResult` whose per-frame vectors hold `markers.n_frames` entries. Every frame is
/// either fitted with finite joints or unfitted (`pose` None, every joint `Unfitted`, a note
/// saying why): never NaN in between. What did not stop the fit (a rig length used for lack of
/// data, lsq failing and the analytic poses kept, a misfitting marker) is in `warnings`.
///
/// Errors (`Error::invalid`, with a message for the user) when the capture lacks a landmark the
/// fit cannot do without (the message lists those missing and those present), when the body
/// frame cannot be fitted, when the humerus or forearm cannot be measured (its end markers are
/// never seen together), when the shoulder marker is missing and no centre of rotation can stand
/// in for it, or when a frame's interremigial curve cannot be built.
///
/// It writes nothing, reads no files and prints nothing; it changes neither the rig nor the
/// markers; it never invents a frame the markers do not place, beyond the carried gaps.
pub fn fit(
    rig: &Rig,
    markers: &Markers,
    up: V3,
    fps: f64,
    opts: &FitOptions,
    progress: &dyn Progress,
) -> Result<FitResult> {
    let mut warnings = check_landmarks(rig, markers)?;
    // Samples no wing could make are left out of everything below, residuals included: a
    // mislabelled click is the capture's error, not the fit's.
    let outliers = impossible_samples(markers);
    warnings.extend(crate::wing::outliers::warning(&outliers));
    let kept = crate::wing::outliers::without(markers, &outliers);
    let markers: &Markers = &kept;
    let body = body_frame(rig, markers, up, fps, opts.forward, &mut warnings)?;
    let bones = bone_lengths(rig, markers);
    let lengths = pose_lengths(rig, &bones, &mut warnings)?;
    let mut wingbeats = wrist_wingbeats(markers, &body, fps);
    let (shoulder_offset, shoulder, shoulder_check) =
        place_shoulder(markers, &body, &bones, opts.side, lengths[0], &mut warnings)?;
    let take = Take {
        rig,
        markers,
        body: &body,
        bones: &bones,
        shoulder: &shoulder,
        side: opts.side,
        lengths,
        lsq_sample_frames: opts.lsq_sample_frames,
    };
    let Solved {
        mut frames,
        lengths,
        offsets,
    } = solve_poses(
        &take,
        opts.solver,
        shoulder_offset.as_ref(),
        wingbeats.frequency_hz,
        &mut warnings,
        progress,
    );
    let carried_frames = carry(&mut frames, &body, opts.side, opts.max_gap, lengths[2]);
    mark_unfitted(&mut frames);

    let rig_arm = rig.bones.humerus.length + rig.bones.forearm.length + rig.bones.manus.length;
    let arm_ratio = lengths.iter().sum::<f64>() / rig_arm;
    let plan = feather_plan(rig, markers, &frames, arm_ratio);
    if plan.marked.is_empty() && !rig.feathers.is_empty() {
        warnings.push(format!(
            "no feather tip was measured: the rig's feathers are scaled with the arm, x{arm_ratio:.2} (the fitted arm {:.1} mm, the rig's {:.1} mm); a rig of this species, or feather tip markers, would measure them",
            lengths.iter().sum::<f64>() * 1e3,
            rig_arm * 1e3
        ));
    }
    let per_frame = per_frame_outputs(rig, markers, &body, opts.side, &frames, &plan, progress)?;
    wingbeats.angles = cycle_statistics(&wingbeats.cycles, &per_frame.angles, fps);
    warnings.extend(crate::wing::facing::disagreement(
        body.facing.as_ref(),
        V3::from(body.forward),
        body.forward_source,
        opts.side,
    ));
    let noise = |l: &str| opts.noise_m.get(l).copied();
    let (marker_residuals, w) = marker_residuals(
        rig,
        markers,
        &body,
        opts.side,
        &frames,
        &offsets,
        &per_frame.feathers,
        &noise,
    );
    warnings.extend(w);
    Ok(FitResult {
        feather_lengths: feather_lengths(rig, &plan),
        fps,
        solver: opts.solver,
        side: opts.side,
        body,
        bones,
        lengths,
        shoulder,
        shoulder_check,
        shoulder_offset,
        frames,
        feathers: per_frame.feathers,
        curve_length: per_frame.curve_length,
        angles: per_frame.angles,
        mesh: per_frame.mesh,
        wingbeats,
        marker_residuals,
        carried_frames,
        outliers,
        warnings,
    })
}

/// The body frame, with its warning added to `warnings`. A bird that does not travel gets a
/// reference that follows its marker's drift, averaged over a wingbeat.
fn body_frame(
    rig: &Rig,
    markers: &Markers,
    up: V3,
    fps: f64,
    forward: Option<V3>,
    warnings: &mut Vec<String>,
) -> Result<BodyFrame> {
    // About a body length a second: a bird is about three times its wing's bones long.
    let nominal_arm: f64 = BoneName::ALL.iter().map(|b| rig.bones.get(*b).length).sum();
    let (mut body, w) = BodyFrame::fit(markers, up, fps, forward, 3.0 * nominal_arm)?;
    warnings.extend(w);
    if !body.travels {
        // Holding station: the reference follows its marker's drift, averaged over a wingbeat
        // (timed from the wrist's height above the reference marker itself).
        let (r, _) = markers.series(body.reference);
        let h: Vec<Option<f64>> = (0..markers.n_frames)
            .map(|f| Some((markers.get(WRIST, f)? - r.get(f).copied().flatten()?).dot(&up)))
            .collect();
        let beat = wingbeats(&h, fps).frequency_hz.unwrap_or(13.0);
        body.follow(markers, (fps / beat).round() as usize);
    }
    Ok(body)
}

/// The humerus, forearm and manus lengths the poses start from, metres: the measured ones, the
/// rig's manus when the markers cannot measure it, with warnings for both that and a humerus
/// that suggests a units mistake.
fn pose_lengths(rig: &Rig, bones: &BoneReport, warnings: &mut Vec<String>) -> Result<[f64; 3]> {
    let mut lengths = BoneName::ALL.map(|b| bones.length(b));
    if lengths[2].is_nan() || lengths[2] <= 0.0 {
        // No wrist-manus distances: the rig's manus, and the report says so.
        lengths[2] = rig.bones.manus.length;
        warnings.push(format!(
            "the manus length is the rig's {:.1} mm: the wrist and manus markers are never seen together",
            lengths[2] * 1e3
        ));
    }
    // A humerus five times the rig's or a fifth of it is a units mistake more often than a bird.
    let ratio = lengths[0] / rig.bones.humerus.length;
    if ratio.is_finite() && !(0.2..=5.0).contains(&ratio) {
        warnings.push(format!(
            "the humerus measures {:.4} m, {} times the rig's {:.4} m: the session's `units` may not be the capture's (1000 is mm given as m, 100 cm as m, 10 mm as cm; their inverses the other way)",
            lengths[0],
            if ratio >= 1.0 { format!("{ratio:.0}") } else { format!("1/{:.0}", 1.0 / ratio) },
            rig.bones.humerus.length
        ));
    }
    if lengths.iter().any(|l| l.is_nan() || *l <= 0.0) {
        return Err(Error::invalid(
            "a bone length could not be measured; give it in the rig with `estimate = false`",
        ));
    }
    Ok(lengths)
}

/// Wingbeats timed from the wrist marker's height in the frozen view: it is present in more
/// frames than full poses.
fn wrist_wingbeats(markers: &Markers, body: &BodyFrame, fps: f64) -> WingbeatSummary {
    let wrist_height: Vec<Option<f64>> = (0..markers.n_frames)
        .map(|f| markers.get(WRIST, f).map(|w| body.frozen(&w, f).z))
        .collect();
    wingbeats(&wrist_height, fps)
}

/// The shoulder joint: its offset from the shoulder marker (when the elbow marker's rotation
/// centre gives one), the model the poses use, and the centre fitted about the body when the
/// marker is not used as it is.
fn place_shoulder(
    markers: &Markers,
    body: &BodyFrame,
    bones: &BoneReport,
    side: Side,
    humerus: f64,
    warnings: &mut Vec<String>,
) -> Result<(Option<ShoulderOffset>, ShoulderModel, Option<ShoulderCheck>)> {
    let offset = shoulder_offset(markers, body, side, humerus);
    let (model, check) = if offset.as_ref().is_some_and(|o| o.used) {
        // The shoulder marker turns the elbow about a fixed centre: it rides on the body, and
        // the centre is the joint, whatever the bone-length spread says of it.
        (ShoulderModel::Marker, None)
    } else {
        shoulder_model(markers, body, bones, humerus, warnings)?
    };
    Ok((offset, model, check))
}

/// What every pose solve of the take reads.
struct Take<'a> {
    rig: &'a Rig,
    markers: &'a Markers,
    body: &'a BodyFrame,
    bones: &'a BoneReport,
    shoulder: &'a ShoulderModel,
    side: Side,
    /// The measured lengths: humerus, forearm, manus, metres.
    lengths: [f64; 3],
    /// `FitOptions::lsq_sample_frames`.
    lsq_sample_frames: usize,
}

/// The poses the fit keeps, with the lengths and marker offsets they were fitted with.
struct Solved {
    frames: Vec<FramePose>,
    lengths: [f64; 3],
    offsets: Vec<(&'static str, Placement, V3)>,
}

/// Every frame's pose by the analytic IK, then, for `lsq`, by least squares started from it.
fn solve_poses(
    take: &Take,
    solver: Solver,
    shoulder_offset: Option<&ShoulderOffset>,
    wingbeat_hz: Option<f64>,
    warnings: &mut Vec<String>,
    progress: &dyn Progress,
) -> Solved {
    let analytic = analytic_poses(take);
    let nominal = nominal_offsets(take);
    match solver {
        Solver::Analytic => Solved {
            frames: analytic,
            lengths: take.lengths,
            offsets: nominal,
        },
        Solver::Lsq => {
            let overrides: Vec<(&'static str, V3, V3)> = shoulder_offset
                .iter()
                .filter(|o| o.used)
                .map(|o| (SHOULDER, V3::from(o.offset_m), V3::from(o.sd_m)))
                .collect();
            lsq_poses(
                take,
                analytic,
                nominal,
                &overrides,
                wingbeat_hz,
                warnings,
                progress,
            )
        }
    }
}

/// The analytic poses on markers moved back by the rig's nominal offsets.
fn analytic_poses(take: &Take) -> Vec<FramePose> {
    let trust_elbow = take.bones.reliable(ELBOW);
    // Markers sit off their landmarks: solve, move each marker back by the rig's nominal offset,
    // and solve again on the corrected markers. The analytic IK keeps marker-to-marker bone
    // lengths, so its shoulder stays at the marker; the rotation centre goes to lsq, which fits
    // the lengths with it.
    let first = solve_analytic(
        take.markers,
        take.body,
        take.lengths,
        take.shoulder,
        trust_elbow,
    );
    let corrected = correct_offsets(take.rig, take.markers, &first, take.body, take.side, &[]);
    solve_analytic(
        &corrected,
        take.body,
        take.lengths,
        take.shoulder,
        trust_elbow,
    )
}

/// The rig's nominal offset of each joint marker the capture has, for the residuals of poses
/// that did not estimate them.
fn nominal_offsets(take: &Take) -> Vec<(&'static str, Placement, V3)> {
    take.rig
        .markers
        .iter()
        .filter_map(|m| {
            let l = landmark_key(&m.landmark)?;
            let place = m.placement()?;
            (take.markers.count(l) > 0).then_some((l, place, m.offset.vector()))
        })
        // A shoulder centre fitted about the body stands in for the shoulder marker.
        .filter(|(_, p, _)| *p != Placement::Body || matches!(take.shoulder, ShoulderModel::Marker))
        .collect()
}

/// The lsq poses, solved again with the marker lengths when its bones stray from them; the
/// analytic poses and nominal offsets when lsq fails.
fn lsq_poses(
    take: &Take,
    analytic: Vec<FramePose>,
    nominal: Vec<(&'static str, Placement, V3)>,
    overrides: &[(&'static str, V3, V3)],
    wingbeat_hz: Option<f64>,
    warnings: &mut Vec<String>,
    progress: &dyn Progress,
) -> Solved {
    let trust = |l: &str| take.bones.reliable(l);
    let mut lsq_opts = LsqOptions {
        sample_frames: take.lsq_sample_frames,
        ..LsqOptions::for_wingbeat(wingbeat_hz.unwrap_or(13.0))
    };
    let solve = |o: &LsqOptions| {
        solve_lsq(
            take.rig,
            take.markers,
            take.body,
            take.lengths,
            take.shoulder,
            &trust,
            take.side,
            &analytic,
            o,
            overrides,
            progress,
        )
    };
    // The bones the markers measure bound what the fit may make of them: a length that
    // `strays` (`LENGTH_BOUND` off its marker distance) is reported, and the take solved again
    // with the marker lengths.
    let mut solved = solve(&lsq_opts);
    if let Ok(r) = &solved {
        let off = strayed_lengths(&r.lengths, &take.lengths);
        if !off.is_empty() {
            warnings.push(format!(
                "lsq's bone lengths strayed more than {:.0}% from the marker distances ({}): not used; the take is fitted with the marker lengths",
                LENGTH_BOUND * 100.0,
                off.join(", ")
            ));
            lsq_opts.length_prior_fraction = 1e-6;
            solved = solve(&lsq_opts);
        }
    }
    match solved {
        Ok(r) => Solved {
            frames: r.frames,
            lengths: r.lengths,
            offsets: r.offsets,
        },
        Err(e) => {
            warnings.push(format!("lsq failed ({e}); the analytic poses are kept"));
            Solved {
                frames: analytic,
                lengths: take.lengths,
                offsets: nominal,
            }
        }
    }
}

/// The humerus and forearm whose fitted length `strays` from the measured one, each as
/// "bone fitted mm against measured mm".
fn strayed_lengths(fitted: &[f64; 3], measured: &[f64; 3]) -> Vec<String> {
    [BoneName::Humerus, BoneName::Forearm]
        .iter()
        .enumerate()
        .filter(|&(k, _)| strays(fitted[k], measured[k]))
        .map(|(k, b)| {
            format!(
                "{} {:.1} mm against {:.1} mm",
                b.as_str(),
                fitted[k] * 1e3,
                measured[k] * 1e3
            )
        })
        .collect()
}

/// A frame is fitted (finite joints) or unfitted with its reason: never NaN in between.
fn mark_unfitted(frames: &mut [FramePose]) {
    for fr in frames {
        if fr
            .pose
            .is_some_and(|p| p.joints().iter().any(|j| !j.iter().all(|v| v.is_finite())))
        {
            fr.pose = None;
            fr.status = [JointStatus::Unfitted; 4];
            fr.note = Some("not fitted: the solver gave no finite pose".into());
        }
        if fr.pose.is_none() {
            fr.status = [JointStatus::Unfitted; 4];
            fr.note.get_or_insert_with(|| "not fitted".into());
        }
    }
}

/// The per-frame outputs, one entry per frame each.
struct PerFrameOutputs {
    feathers: Vec<Option<Vec<V3>>>,
    curve_length: Vec<Option<f64>>,
    angles: Vec<Option<Angles>>,
    mesh: Vec<Option<(f64, f64)>>,
}

/// Feathers, angles and marker mesh of every frame, computed in parallel (frames are independent
/// from here on) and returned in frame order.
fn per_frame_outputs(
    rig: &Rig,
    markers: &Markers,
    body: &BodyFrame,
    side: Side,
    frames: &[FramePose],
    plan: &FeatherPlan,
    progress: &dyn Progress,
) -> Result<PerFrameOutputs> {
    let n = markers.n_frames;
    let ctx = FrameContext {
        rig,
        markers,
        body,
        side,
        plan,
        lateral: body.from_body(&V3::new(0.0, side.lateral_sign(), 0.0)),
    };
    progress.start("feathers and angles", n as u64);
    let per_frame: Result<Vec<PerFrame>> = (0..n)
        .into_par_iter()
        .map(|f| {
            let out = ctx.outputs(&frames[f], f);
            progress.advance(1);
            out
        })
        .collect();
    progress.finish();
    let per_frame = per_frame?;
    let mut out = PerFrameOutputs {
        feathers: Vec::with_capacity(n),
        curve_length: Vec::with_capacity(n),
        angles: Vec::with_capacity(n),
        mesh: Vec::with_capacity(n),
    };
    for p in per_frame {
        out.feathers.push(p.feathers);
        out.curve_length.push(p.curve_length);
        out.angles.push(p.angles);
        out.mesh.push(p.mesh);
    }
    Ok(out)
}

/// What one frame's feathers, angles and marker mesh are computed from.
struct FrameContext<'a> {
    rig: &'a Rig,
    markers: &'a Markers,
    body: &'a BodyFrame,
    side: Side,
    plan: &'a FeatherPlan,
    /// The direction the wing extends, calibration axes: the mesh's span is measured along it.
    lateral: V3,
}

impl FrameContext<'_> {
    /// Frame `f`'s marker mesh, and, when it is fitted, its angles and (with a placed hand) its
    /// feathers.
    fn outputs(&self, frame: &FramePose, f: usize) -> Result<PerFrame> {
        let verts: [Option<V3>; 8] = VERTICES.map(|v| self.markers.get(v, f));
        let mut out = PerFrame {
            mesh: area_and_span(&verts, &self.lateral),
            ..Default::default()
        };
        let Some(pose) = frame.pose else {
            return Ok(out);
        };
        let hand = frame.status[3] != JointStatus::Unfitted;
        let mut a = angles(&pose, self.body, self.side);
        if !hand {
            a.wrist_deg = f64::NAN;
        }
        out.angles = Some(a);
        // Feathers ride on the hand: an unplaced hand places none.
        if !hand {
            return Ok(out);
        }
        if let Some(ctrl) = control_points(self.rig, self.side, self.markers, self.body, &pose, f) {
            let (tips, len) = feather_tips(self.rig, &pose, ctrl, self.plan)?;
            out.feathers = Some(tips);
            out.curve_length = Some(len);
        }
        Ok(out)
    }
}

/// Each feather's rig length and the length the plan used.
fn feather_lengths(rig: &Rig, plan: &FeatherPlan) -> Vec<FeatherLength> {
    rig.feathers
        .iter()
        .zip(&plan.lengths)
        .map(|(f, l)| FeatherLength {
            feather: f.name.clone(),
            rig_m: f.length,
            used_m: *l,
            measured: plan.marked.iter().any(|m| rig.feathers[m.0].name == f.name),
        })
        .collect()
}

/// Frames that were not fitted, grouped by reason.
#[derive(Debug, Clone, Serialize)]
pub struct Unfitted {
    /// The frames' note, as the solver wrote it ("not fitted" when it wrote none).
    pub reason: String,
    /// Frame indices from 0, ascending.
    pub frames: Vec<usize>,
}

/// One joint's frames by status; the three add up to the take's frames.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct JointCounts {
    /// Placed by that frame's markers.
    pub fitted: usize,
    /// Carried across a gap from fitted neighbours.
    pub carried: usize,
    /// Not placed (joints.csv writes NaN).
    pub unfitted: usize,
}

/// How much of one landmark's track the capture has, and how much of it was measured.
#[derive(Debug, Clone, Serialize)]
pub struct MarkerCoverage {
    /// The rig landmark (dorsal duplicates merged into it).
    pub landmark: &'static str,
    /// Frames with a position.
    pub present: usize,
    /// Fraction of the present samples that were filled (not measured) somewhere upstream.
    pub filled_fraction: f64,
    /// Fraction of the present samples that the 2D smoothing replaced.
    pub smoothed_fraction: f64,
}

/// report.json of a fit directory.
#[derive(Debug, Clone, Serialize)]
pub struct Report<'a> {
    /// `formats::fit_dir::REPORT_VERSION`: the layout's version, for readers.
    pub report_version: u32,
    /// The solver asked for.
    pub solver: Solver,
    /// The side of the wing in the capture.
    pub side: Side,
    /// The units of every length in the report: always `m`.
    pub units: &'static str,
    /// The capture's frame rate, frames per second.
    pub fps: f64,
    /// Frames in the take.
    pub frames: usize,
    /// Frames with at least one marker: the digitised part of the take.
    pub marked_frames: usize,
    /// Frames with a pose, carried ones included.
    pub fitted_frames: usize,
    /// Frames without a pose, grouped by reason.
    pub unfitted: Vec<Unfitted>,
    /// Fitted frames the solver had to adjust (a wrist moved into reach, a solver fallback).
    pub adjusted: Vec<Unfitted>,
    /// The fit's warnings, in the order found.
    pub warnings: &'a [String],
    /// The body frame.
    pub body: &'a BodyFrame,
    /// Bone-length statistics from the markers, and which markers look unreliable.
    pub bones: &'a BoneReport,
    /// Lengths used by the pose solve, metres: humerus, forearm, manus.
    pub lengths_m: [f64; 3],
    /// Where the shoulder joint comes from.
    pub shoulder: &'a ShoulderModel,
    /// The shoulder centre fitted to the elbow's path, when the shoulder marker looked unreliable.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shoulder_check: &'a Option<ShoulderCheck>,
    /// The shoulder joint's place from its marker, as the elbow marker's centre of rotation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shoulder_offset: &'a Option<ShoulderOffset>,
    /// Fitted frames inside a gap, carried across from their fitted neighbours.
    pub carried_frames: usize,
    /// Per joint: frames it was fitted from markers, carried, or left unfitted.
    pub joints: BTreeMap<&'static str, JointCounts>,
    /// Per marker: the fit against the measured markers.
    pub marker_residuals: &'a [MarkerResidual],
    /// Per feather: the rig's length and the one used.
    pub feather_lengths: &'a [FeatherLength],
    /// Marker samples left out of the fit as digitising errors: no wing could make them.
    pub outliers: &'a [Outlier],
    /// Per landmark of the capture, by name: its coverage and provenance.
    pub markers: Vec<MarkerCoverage>,
    /// Wingbeat cycles and rates.
    pub wingbeats: &'a WingbeatSummary,
    /// The marker mesh's mean area over the frames that have all its markers, m^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh_area_m2_mean: Option<f64>,
    /// The marker mesh's largest semi-span over those frames, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh_span_m_max: Option<f64>,
    /// The interremigial curve's mean length over the frames with feathers, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curve_length_m_mean: Option<f64>,
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (n, s) = v.fold((0usize, 0.0), |(n, s), x| (n + 1, s + x));
    (n > 0).then(|| s / n as f64)
}

impl FitResult {
    /// report.json's content for this fit; `markers` are the ones it was fitted to, for their
    /// coverage. Borrows the fit's own parts rather than copying them.
    pub fn report<'a>(&'a self, markers: &Markers) -> Report<'a> {
        let (unfitted, adjusted) = self.frame_notes();
        Report {
            report_version: crate::formats::fit_dir::REPORT_VERSION,
            solver: self.solver,
            side: self.side,
            units: "m",
            fps: self.fps,
            frames: self.frames.len(),
            marked_frames: (0..markers.n_frames)
                .filter(|&f| markers.landmarks().any(|l| markers.get(l, f).is_some()))
                .count(),
            fitted_frames: self.frames.iter().filter(|f| f.pose.is_some()).count(),
            unfitted,
            adjusted,
            warnings: &self.warnings,
            body: &self.body,
            bones: &self.bones,
            lengths_m: self.lengths,
            shoulder: &self.shoulder,
            shoulder_check: &self.shoulder_check,
            shoulder_offset: &self.shoulder_offset,
            carried_frames: self.carried_frames,
            joints: self.joint_counts(),
            marker_residuals: &self.marker_residuals,
            feather_lengths: &self.feather_lengths,
            outliers: &self.outliers,
            markers: marker_coverage(markers),
            wingbeats: &self.wingbeats,
            mesh_area_m2_mean: mean(self.mesh.iter().flatten().map(|m| m.0)),
            mesh_span_m_max: self.mesh.iter().flatten().map(|m| m.1).reduce(f64::max),
            curve_length_m_mean: mean(self.curve_length.iter().flatten().copied()),
        }
    }

    /// Unfitted frames, and fitted ones the solver had to adjust, each grouped by what its note
    /// said, groups in order of first appearance.
    fn frame_notes(&self) -> (Vec<Unfitted>, Vec<Unfitted>) {
        let mut unfitted: Vec<Unfitted> = Vec::new();
        let mut adjusted: Vec<Unfitted> = Vec::new();
        for (f, fr) in self.frames.iter().enumerate() {
            let (list, reason) = match (&fr.pose, &fr.note) {
                (None, note) => (
                    &mut unfitted,
                    note.clone().unwrap_or_else(|| "not fitted".into()),
                ),
                (Some(_), Some(note)) => (&mut adjusted, note.clone()),
                (Some(_), None) => continue,
            };
            match list.iter_mut().find(|u| u.reason == reason) {
                Some(u) => u.frames.push(f),
                None => list.push(Unfitted {
                    reason,
                    frames: vec![f],
                }),
            }
        }
        (unfitted, adjusted)
    }

    /// Per joint (`JOINTS`): how many frames placed it from markers, carried it, or left it.
    fn joint_counts(&self) -> BTreeMap<&'static str, JointCounts> {
        JOINTS
            .iter()
            .enumerate()
            .map(|(k, j)| {
                let count =
                    |s: JointStatus| self.frames.iter().filter(|f| f.status[k] == s).count();
                (
                    *j,
                    JointCounts {
                        fitted: count(JointStatus::Fitted),
                        carried: count(JointStatus::Carried),
                        unfitted: count(JointStatus::Unfitted),
                    },
                )
            })
            .collect()
    }
}

/// Per landmark of the capture: how many frames have it, and what fraction of those samples were
/// filled or smoothed upstream.
fn marker_coverage(markers: &Markers) -> Vec<MarkerCoverage> {
    markers
        .landmarks()
        .map(|l| {
            let present = markers.count(l);
            let of = |p: Provenance| {
                (0..markers.n_frames)
                    .filter(|&f| markers.provenance(l, f) == p)
                    .count() as f64
                    / present.max(1) as f64
            };
            MarkerCoverage {
                landmark: l,
                present,
                filled_fraction: of(Provenance::Filled),
                smoothed_fraction: of(Provenance::Smoothed),
            }
        })
        .collect()
}
