//! The fitting pipeline: capture markers -> body frame -> bone lengths -> pose per frame ->
//! feathers, kinematics, marker mesh and wingbeats, with a report that says how good each part is.

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::Serialize;

use crate::V3;
use crate::capture::tracks::Provenance;
use crate::error::{Error, Result};
use crate::session::Solver;
use crate::wing::MIN_FRAMES;
use crate::wing::body::BodyFrame;
use crate::wing::bones::{BoneReport, bone_lengths};
use crate::wing::carry::carry;
use crate::wing::feathers::{FeatherPlan, control_points, feather_tips, insertion};
use crate::wing::kinematics::{Angles, WingbeatSummary, angles, wingbeats};
use crate::wing::lsq::{LsqOptions, solve_lsq};
use crate::wing::marker_mesh::{VERTICES, area_and_span};
use crate::wing::markers::Markers;
use crate::wing::pose::{
    FramePose, JOINTS, JointStatus, ShoulderModel, correct_offsets, solve_analytic,
};
use crate::wing::residuals::{MarkerResidual, marker_residuals};
use crate::wing::rig::{BoneName, Placement, Rig, SHOULDER_POINT, Side, base_landmark};
use crate::wing::shoulder::{ShoulderCheck, ShoulderOffset, shoulder_model, shoulder_offset};

#[derive(Debug, Clone)]
pub struct FitOptions {
    pub solver: Solver,
    /// The side of the wing in the capture (the rig's side, or the other one when mirrored).
    pub side: Side,
    /// The bird's forward axis when the session gives it (`[body] forward`), calibration axes.
    pub forward: Option<V3>,
    /// Longest run of frames (or of a hand's frames) carried across between fitted ones.
    pub max_gap: usize,
    /// Each landmark's reconstruction noise, metres, when the capture says it.
    pub noise_m: BTreeMap<&'static str, f64>,
}

impl FitOptions {
    pub fn new(solver: Solver, side: Side) -> FitOptions {
        FitOptions {
            solver,
            side,
            forward: None,
            max_gap: 30,
            noise_m: BTreeMap::new(),
        }
    }
}

pub struct FitResult {
    pub fps: f64,
    pub solver: Solver,
    pub side: Side,
    pub body: BodyFrame,
    pub bones: BoneReport,
    pub lengths: [f64; 3],
    pub shoulder: ShoulderModel,
    pub shoulder_check: Option<ShoulderCheck>,
    pub shoulder_offset: Option<ShoulderOffset>,
    pub frames: Vec<FramePose>,
    pub feathers: Vec<Option<Vec<V3>>>,
    pub curve_length: Vec<Option<f64>>,
    pub angles: Vec<Option<Angles>>,
    pub mesh: Vec<Option<(f64, f64)>>,
    pub wingbeats: WingbeatSummary,
    pub marker_residuals: Vec<MarkerResidual>,
    pub carried_frames: usize,
    pub feather_lengths: Vec<FeatherLength>,
    pub warnings: Vec<String>,
}

/// A feather's length: the rig's, and the one the fit used (measured from its tip marker for a
/// marked feather; scaled like its marked neighbours otherwise).
#[derive(Debug, Clone, Serialize)]
pub struct FeatherLength {
    pub feather: String,
    pub rig_m: f64,
    pub used_m: f64,
    pub measured: bool,
}

/// The feathers' plan for this take: each marked feather's length is the median distance from its
/// insertion to its tip marker over the fitted frames (a real feather is not the rig's), and the
/// others are scaled by the ratio of their nearest marked neighbours, interpolated along the wing.
fn feather_plan(rig: &Rig, markers: &Markers, frames: &[FramePose]) -> FeatherPlan {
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
    for (l, why) in [("wrist", "the end of the two-bone chain")] {
        if !has(l) {
            missing.push(format!("`{l}` ({why})"));
        }
    }
    if !(has("shoulder") || (has("elbow") && has("hip"))) {
        missing.push("`shoulder`, or `elbow` and `hip` (a shoulder centre fitted from the elbow path about the body)".into());
    }
    if !has("elbow") && !has("s2_tip") {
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

/// Fits the wing to the markers: body frame, bone lengths, the shoulder, the pose of every frame
/// the markers allow (then short gaps carried), feathers, kinematics, wingbeats and the residuals
/// that say how well it fits. `up` is the calibration frame's up axis; `fps` the capture's rate.
pub fn fit(rig: &Rig, markers: &Markers, up: V3, fps: f64, opts: &FitOptions) -> Result<FitResult> {
    let mut warnings = check_landmarks(rig, markers)?;
    // About a body length a second: a bird is about three times its wing's bones long.
    let nominal_arm: f64 = BoneName::ALL.iter().map(|b| rig.bones.get(*b).length).sum();
    let (mut body, w) = BodyFrame::fit(markers, up, fps, opts.forward, 3.0 * nominal_arm)?;
    warnings.extend(w);
    if !body.travels {
        // Holding station: the reference follows its marker's drift, averaged over a wingbeat
        // (timed from the wrist's height above the reference marker itself).
        let (r, _) = markers.series(body.reference);
        let h: Vec<Option<f64>> = (0..markers.n_frames)
            .map(|f| Some((markers.get("wrist", f)? - r.get(f).copied().flatten()?).dot(&up)))
            .collect();
        let beat = wingbeats(&h, fps).frequency_hz.unwrap_or(13.0);
        body.follow(markers, (fps / beat).round() as usize);
    }
    let bones = bone_lengths(rig, markers);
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

    // Timing comes from the wrist marker itself: it is present in more frames than full poses.
    let n = markers.n_frames;
    let wrist_height: Vec<Option<f64>> = (0..n)
        .map(|f| markers.get("wrist", f).map(|w| body.frozen(&w, f).z))
        .collect();
    let wingbeats = wingbeats(&wrist_height, fps);

    let shoulder_offset = shoulder_offset(markers, &body, opts.side, lengths[0]);
    let (shoulder, shoulder_check) = if shoulder_offset.as_ref().is_some_and(|o| o.used) {
        // The shoulder marker turns the elbow about a fixed centre: it rides on the body, and
        // the centre is the joint, whatever the bone-length spread says of it.
        (ShoulderModel::Marker, None)
    } else {
        shoulder_model(markers, &body, &bones, lengths[0], &mut warnings)?
    };
    let trust_elbow = bones.reliable("elbow");
    let overrides: Vec<(&'static str, V3, V3)> = shoulder_offset
        .iter()
        .filter(|o| o.used)
        .map(|o| ("shoulder", V3::from(o.offset_m), V3::from(o.sd_m)))
        .collect();
    // Markers sit off their landmarks: solve, move each marker back by the rig's nominal offset,
    // and solve again on the corrected markers. The analytic IK keeps marker-to-marker bone
    // lengths, so its shoulder stays at the marker; the rotation centre goes to lsq, which fits
    // the lengths with it.
    let first = solve_analytic(markers, &body, lengths, &shoulder, trust_elbow);
    let corrected = correct_offsets(rig, markers, &first, &body, opts.side, &[]);
    let analytic = solve_analytic(&corrected, &body, lengths, &shoulder, trust_elbow);
    let nominal: Vec<(&'static str, Placement, V3)> = rig
        .markers
        .iter()
        .filter_map(|m| {
            let l = base_landmark(&m.landmark)?;
            let place = m.placement()?;
            (markers.count(l) > 0).then_some((l, place, m.offset.vector()))
        })
        // A shoulder centre fitted about the body stands in for the shoulder marker.
        .filter(|(_, p, _)| *p != Placement::Body || matches!(shoulder, ShoulderModel::Marker))
        .collect();
    let (mut frames, lengths, offsets) = match opts.solver {
        Solver::Analytic => (analytic, lengths, nominal),
        Solver::Lsq => {
            let trust = |l: &str| bones.reliable(l);
            let mut lsq_opts = LsqOptions::for_wingbeat(wingbeats.frequency_hz.unwrap_or(13.0));
            let solve = |o: &LsqOptions| {
                solve_lsq(
                    rig, markers, &body, lengths, &shoulder, &trust, opts.side, &analytic, o,
                    &overrides,
                )
            };
            // The bones the markers measure bound what the fit may make of them: a length more
            // than 10% off its marker distance is the markers' slide and the body's unseen
            // turns absorbed into the skeleton, not a bone. It is reported, and the take
            // solved again with the marker lengths.
            let mut solved = solve(&lsq_opts);
            if let Ok(r) = &solved {
                let off: Vec<String> = [BoneName::Humerus, BoneName::Forearm]
                    .iter()
                    .enumerate()
                    .filter(|&(k, _)| (r.lengths[k] - lengths[k]).abs() > 0.1 * lengths[k])
                    .map(|(k, b)| {
                        format!(
                            "{} {:.1} mm against {:.1} mm",
                            b.as_str(),
                            r.lengths[k] * 1e3,
                            lengths[k] * 1e3
                        )
                    })
                    .collect();
                if !off.is_empty() {
                    warnings.push(format!(
                        "lsq's bone lengths strayed more than 10% from the marker distances ({}): not used; the take is fitted with the marker lengths",
                        off.join(", ")
                    ));
                    lsq_opts.length_prior_fraction = 1e-6;
                    solved = solve(&lsq_opts);
                }
            }
            match solved {
                Ok(r) => (r.frames, r.lengths, r.offsets),
                Err(e) => {
                    warnings.push(format!("lsq failed ({e}); the analytic poses are kept"));
                    (analytic, lengths, nominal)
                }
            }
        }
    };
    let carried_frames = carry(&mut frames, &body, opts.side, opts.max_gap, lengths[2]);
    // A frame is fitted (finite joints) or unfitted with its reason: never NaN in between.
    for fr in &mut frames {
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

    let n = markers.n_frames;
    let plan = feather_plan(rig, markers, &frames);
    let lateral = body.from_body(&V3::new(0.0, opts.side.lateral_sign(), 0.0));
    // Frames are independent from here on.
    let per_frame: Vec<PerFrame> = (0..n)
        .into_par_iter()
        .map(|f| -> Result<PerFrame> {
            let verts: [Option<V3>; 8] = VERTICES.map(|v| markers.get(v, f));
            let mut out = PerFrame {
                mesh: area_and_span(&verts, &lateral),
                ..Default::default()
            };
            let Some(pose) = frames[f].pose else {
                return Ok(out);
            };
            let hand = frames[f].status[3] != JointStatus::Unfitted;
            let mut a = angles(&pose, &body, opts.side);
            if !hand {
                a.wrist_deg = f64::NAN;
            }
            out.angles = Some(a);
            // Feathers ride on the hand: an unplaced hand places none.
            if !hand {
                return Ok(out);
            }
            if let Some(ctrl) = control_points(rig, opts.side, markers, &body, &pose, f) {
                let (tips, len) = feather_tips(rig, &pose, ctrl, &plan)?;
                out.feathers = Some(tips);
                out.curve_length = Some(len);
            }
            Ok(out)
        })
        .collect::<Result<_>>()?;
    let mut feathers = Vec::with_capacity(n);
    let mut curve_length = Vec::with_capacity(n);
    let mut ang = Vec::with_capacity(n);
    let mut mesh = Vec::with_capacity(n);
    for p in per_frame {
        feathers.push(p.feathers);
        curve_length.push(p.curve_length);
        ang.push(p.angles);
        mesh.push(p.mesh);
    }
    let noise = |l: &str| opts.noise_m.get(l).copied();
    let (marker_residuals, w) = marker_residuals(
        rig, markers, &body, opts.side, &frames, &offsets, &feathers, &noise,
    );
    warnings.extend(w);
    Ok(FitResult {
        feather_lengths: rig
            .feathers
            .iter()
            .zip(&plan.lengths)
            .map(|(f, l)| FeatherLength {
                feather: f.name.clone(),
                rig_m: f.length,
                used_m: *l,
                measured: plan.marked.iter().any(|m| rig.feathers[m.0].name == f.name),
            })
            .collect(),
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
        feathers,
        curve_length,
        angles: ang,
        mesh,
        wingbeats,
        marker_residuals,
        carried_frames,
        warnings,
    })
}

/// Frames that were not fitted, grouped by reason.
#[derive(Debug, Clone, Serialize)]
pub struct Unfitted {
    pub reason: String,
    pub frames: Vec<usize>,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct JointCounts {
    pub fitted: usize,
    pub carried: usize,
    pub unfitted: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct MarkerCoverage {
    pub landmark: &'static str,
    pub present: usize,
    /// Fraction of the present samples that were filled (not measured) somewhere upstream.
    pub filled_fraction: f64,
    pub smoothed_fraction: f64,
}

/// report.json of a fit directory.
#[derive(Debug, Clone, Serialize)]
pub struct Report<'a> {
    /// `formats::fit_dir::REPORT_VERSION`: the layout's version, for readers.
    pub report_version: u32,
    pub solver: Solver,
    pub side: Side,
    pub units: &'static str,
    pub fps: f64,
    pub frames: usize,
    /// Frames with at least one marker: the digitised part of the take.
    pub marked_frames: usize,
    pub fitted_frames: usize,
    pub unfitted: Vec<Unfitted>,
    /// Fitted frames the solver had to adjust (a wrist moved into reach, a solver fallback).
    pub adjusted: Vec<Unfitted>,
    pub warnings: &'a [String],
    pub body: &'a BodyFrame,
    pub bones: &'a BoneReport,
    /// Lengths used by the pose solve, metres: humerus, forearm, manus.
    pub lengths_m: [f64; 3],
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
    pub markers: Vec<MarkerCoverage>,
    pub wingbeats: &'a WingbeatSummary,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh_area_m2_mean: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh_span_m_max: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curve_length_m_mean: Option<f64>,
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (n, s) = v.fold((0usize, 0.0), |(n, s), x| (n + 1, s + x));
    (n > 0).then(|| s / n as f64)
}

impl FitResult {
    pub fn report<'a>(&'a self, markers: &Markers) -> Report<'a> {
        let mut unfitted: Vec<Unfitted> = Vec::new();
        let mut adjusted: Vec<Unfitted> = Vec::new();
        for (f, fr) in self.frames.iter().enumerate() {
            // Unfitted frames, and fitted ones the solver had to adjust, grouped by what it said.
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
        let cover = markers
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
            .collect();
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
            joints: JOINTS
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
                .collect(),
            marker_residuals: &self.marker_residuals,
            feather_lengths: &self.feather_lengths,
            markers: cover,
            wingbeats: &self.wingbeats,
            mesh_area_m2_mean: mean(self.mesh.iter().flatten().map(|m| m.0)),
            mesh_span_m_max: self.mesh.iter().flatten().map(|m| m.1).reduce(f64::max),
            curve_length_m_mean: mean(self.curve_length.iter().flatten().copied()),
        }
    }
}
