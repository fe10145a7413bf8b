//! The fitting pipeline: capture markers -> body frame -> bone lengths -> pose per frame ->
//! feathers, kinematics, marker mesh and wingbeats, with a report that says how good each part is.

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::Serialize;

use crate::V3;
use crate::error::{Error, Result};
use crate::session::Solver;
use crate::tracks::Provenance;
use crate::wing::body::BodyFrame;
use crate::wing::bones::{BoneReport, bone_lengths};
use crate::wing::feathers::{control_points, feather_tips};
use crate::wing::kinematics::{Angles, WingbeatSummary, angles, wingbeats};
use crate::wing::marker_mesh::{VERTICES, area_and_span};
use crate::wing::markers::Markers;
use crate::wing::pose::{FramePose, ShoulderModel, correct_offsets, fit_sphere, solve_analytic};
use crate::wing::rig::{BoneName, Rig, SHOULDER_POINT, Side};

#[derive(Debug, Clone, Copy)]
pub struct FitOptions {
    pub solver: Solver,
    /// The side of the wing in the capture (the rig's side, or the other one when mirrored).
    pub side: Side,
}

pub struct FitResult {
    pub fps: f64,
    pub solver: Solver,
    pub side: Side,
    pub body: BodyFrame,
    pub bones: BoneReport,
    pub lengths: [f64; 3],
    pub shoulder: ShoulderModel,
    pub frames: Vec<FramePose>,
    pub feathers: Vec<Option<Vec<V3>>>,
    pub curve_length: Vec<Option<f64>>,
    pub angles: Vec<Option<Angles>>,
    pub mesh: Vec<Option<(f64, f64)>>,
    pub wingbeats: WingbeatSummary,
    pub warnings: Vec<String>,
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
    for (l, why) in [
        ("wrist", "the end of the two-bone chain"),
        ("manus", "the manus direction"),
    ] {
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

pub fn fit(rig: &Rig, markers: &Markers, up: V3, fps: f64, opts: FitOptions) -> Result<FitResult> {
    let warnings = check_landmarks(rig, markers)?;
    let body = BodyFrame::fit(markers, up, fps)?;
    let bones = bone_lengths(rig, markers);
    let mut lengths =
        [BoneName::Humerus, BoneName::Forearm, BoneName::Manus].map(|b| bones.length(b));

    let shoulder_ok = markers.count("shoulder") >= 10 && bones.reliable("shoulder");
    let shoulder = if shoulder_ok {
        ShoulderModel::Marker
    } else {
        let path: Vec<V3> = (0..markers.n_frames)
            .filter_map(|f| markers.get("elbow", f).map(|e| body.frozen(&e, f)))
            .collect();
        let (c, r, rms) = fit_sphere(&path).ok_or_else(|| {
            Error::invalid("the shoulder marker is missing or unreliable, and the elbow path is too short for a centre-of-rotation fit")
        })?;
        if rig.bones.humerus.estimate {
            lengths[0] = r;
        }
        ShoulderModel::Sphere {
            centre: c.into(),
            radius_m: r,
            rms_m: rms,
        }
    };
    if lengths.iter().any(|l| l.is_nan() || *l <= 0.0) {
        return Err(Error::invalid(
            "a bone length could not be measured; give it in the rig with `estimate = false`",
        ));
    }
    let trust_elbow = bones.reliable("elbow");
    // Markers sit off their landmarks: solve, move each marker back along the arm's normal by the
    // rig's offset, and solve again on the corrected markers.
    let first = solve_analytic(markers, &body, lengths, &shoulder, trust_elbow);
    let corrected = correct_offsets(rig, markers, &first, up);
    let mut analytic = solve_analytic(&corrected, &body, lengths, &shoulder, trust_elbow);
    // Residuals are reported against the markers as measured.
    for (f, fr) in analytic.iter_mut().enumerate() {
        if let Some(p) = fr.pose {
            fr.residuals = crate::wing::pose::residuals(markers, &p, f);
        }
    }
    let frames = match opts.solver {
        Solver::Analytic => analytic,
        Solver::Lsq => {
            let trust = |l: &str| bones.reliable(l);
            crate::wing::lsq::solve_lsq(
                rig,
                markers,
                &body,
                lengths,
                &shoulder,
                &trust,
                opts.side,
                &analytic,
                &crate::wing::lsq::LsqOptions::default(),
            )?
        }
    };

    let mut frames = frames;
    for fr in frames.iter_mut().filter(|f| f.pose.is_some()) {
        fr.status = [crate::wing::pose::JointStatus::Fitted; 4];
    }
    let n = markers.n_frames;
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
            out.angles = Some(angles(&pose, &body, opts.side));
            if let Some(ctrl) = control_points(rig, opts.side, markers, &body, &pose, f) {
                let (tips, len) = feather_tips(rig, &pose, ctrl)?;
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
    // Timing comes from the wrist marker itself: it is present in more frames than full poses.
    let wrist_height: Vec<Option<f64>> = (0..n)
        .map(|f| markers.get("wrist", f).map(|w| body.frozen(&w, f).z))
        .collect();
    let wingbeats = wingbeats(&wrist_height, fps);
    Ok(FitResult {
        fps,
        solver: opts.solver,
        side: opts.side,
        body,
        bones,
        lengths,
        shoulder,
        frames,
        feathers,
        curve_length,
        angles: ang,
        mesh,
        wingbeats,
        warnings,
    })
}

/// Per-marker residual statistics over the fitted frames, metres.
#[derive(Debug, Clone, Serialize)]
pub struct ResidualStats {
    pub landmark: &'static str,
    pub frames: usize,
    pub rms_m: f64,
    pub max_m: f64,
}

impl FitResult {
    pub fn residual_stats(&self) -> Vec<ResidualStats> {
        let mut by: BTreeMap<&'static str, Vec<f64>> = BTreeMap::new();
        for fr in &self.frames {
            for (l, r) in &fr.residuals {
                by.entry(l).or_default().push(*r);
            }
        }
        by.into_iter()
            .map(|(l, v)| ResidualStats {
                landmark: l,
                frames: v.len(),
                rms_m: (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt(),
                max_m: v.iter().cloned().fold(0.0, f64::max),
            })
            .collect()
    }
}

/// Frames that were not fitted, grouped by reason.
#[derive(Debug, Clone, Serialize)]
pub struct Unfitted {
    pub reason: String,
    pub frames: Vec<usize>,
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
    pub solver: Solver,
    pub side: Side,
    pub units: &'static str,
    pub fps: f64,
    pub frames: usize,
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
    pub residuals: Vec<ResidualStats>,
    pub markers: Vec<MarkerCoverage>,
    pub wingbeats: &'a WingbeatSummary,
    pub mesh_area_m2_mean: Option<f64>,
    pub mesh_span_m_max: Option<f64>,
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
            solver: self.solver,
            side: self.side,
            units: "m",
            fps: self.fps,
            frames: self.frames.len(),
            fitted_frames: self.frames.iter().filter(|f| f.pose.is_some()).count(),
            unfitted,
            adjusted,
            warnings: &self.warnings,
            body: &self.body,
            bones: &self.bones,
            lengths_m: self.lengths,
            shoulder: &self.shoulder,
            residuals: self.residual_stats(),
            markers: cover,
            wingbeats: &self.wingbeats,
            mesh_area_m2_mean: mean(self.mesh.iter().flatten().map(|m| m.0)),
            mesh_span_m_max: self.mesh.iter().flatten().map(|m| m.1).reduce(f64::max),
            curve_length_m_mean: mean(self.curve_length.iter().flatten().copied()),
        }
    }
}
