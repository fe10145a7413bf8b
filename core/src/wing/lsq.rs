//! The `lsq` pose solver: weighted least squares over every available marker, solved for all the
//! frames of a run at once. Per frame the unknowns are the arm chain's six joint angles (see
//! `pose::Chain`); the data are the joint markers (elbow, wrist, manus, each modelled off its
//! landmark by the rig's ventral offset) and the marked feathers (p9/p4/s2 tips and mid-shaft
//! markers must sit at their lengths from their insertions); a smoothness term penalises the
//! angles' second differences across frames, in rad/s^2 so that it means the same at any frame
//! rate. Joint limits bound every step. The problem is banded (each frame couples only with its
//! two neighbours on each side), so each Gauss-Newton step is one banded solve: OpenSim's IK with
//! coherence in time, without the frame-by-frame lag of warm starts.

use crate::V3;
use crate::band::Band;
use crate::error::Result;
use crate::wing::body::BodyFrame;
use crate::wing::markers::Markers;
use crate::wing::pose::{Chain, FramePose, Pose, ShoulderModel, chain_of, forward, shoulder_at};
use crate::wing::rig::{BoneName, Rig, Side, base_landmark};

/// Weights of the least-squares terms.
#[derive(Debug, Clone, Copy)]
pub struct LsqOptions {
    /// Standard deviation of a trusted joint marker about its model position, metres.
    pub marker_sd_m: f64,
    /// For a marker the bone-length report calls unreliable.
    pub unreliable_sd_m: f64,
    /// How far a feather marker may sit from its length along the feather, metres.
    pub feather_sd_m: f64,
    /// Expected angular acceleration, rad/s^2: larger follows the data more closely.
    pub acceleration_sd: f64,
    pub iterations: usize,
}

impl Default for LsqOptions {
    fn default() -> Self {
        LsqOptions {
            marker_sd_m: 0.001,
            unreliable_sd_m: 0.004,
            feather_sd_m: 0.0015,
            acceleration_sd: 4000.0,
            iterations: 12,
        }
    }
}

const NP: usize = 6;

/// One frame's observations in right-wing body axes, relative to the shoulder.
struct Obs {
    /// The shoulder marker's ventral offset: the joint sits this far dorsal of the marker.
    shoulder_offset: f64,
    joints: Vec<(usize, V3, f64, f64)>, // (joint index 0 elbow 1 wrist 2 manus, marker, offset, weight)
    feathers: Vec<(BoneName, f64, V3, f64, f64)>, // (bone, insertion fraction, marker, expected distance, weight)
}

fn residuals(c: &[f64; NP], lengths: [f64; 3], o: &Obs, out: &mut Vec<f64>) {
    out.clear();
    let ([e, w, m], n) = forward(&Chain::from_array(*c), lengths);
    let s = n * o.shoulder_offset;
    let (e, w, m) = (s + e, s + w, s + m);
    let joint = [e, w, m];
    for &(j, mk, off, wt) in &o.joints {
        let r = (joint[j] - n * off - mk) * wt;
        out.extend([r.x, r.y, r.z]);
    }
    for &(bone, at, mk, dist, wt) in &o.feathers {
        let ins = match bone {
            BoneName::Humerus => s + (e - s) * at,
            BoneName::Forearm => e + (w - e) * at,
            BoneName::Manus => w + (m - w) * at,
        };
        out.push(((mk - ins).norm() - dist) * wt);
    }
}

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
) -> Result<Vec<FramePose>> {
    let n = markers.n_frames;
    let mirror = |v: V3| {
        if side == Side::Left {
            V3::new(v.x, -v.y, v.z)
        } else {
            v
        }
    };
    let offset = |l: &str| {
        rig.markers
            .iter()
            .find(|m| base_landmark(&m.landmark) == Some(l))
            .map_or(0.0, |m| m.offset)
    };
    let feather_markers: Vec<(&str, &str, f64)> = vec![
        ("p9_tip", "p9", 1.0),
        ("p9_mid", "p9", 0.5),
        ("p4_tip", "p4", 1.0),
        ("p4_mid", "p4", 0.5),
        ("s2_tip", "s2", 1.0),
    ];
    // Body-axes observations per frame, for the frames the analytic solve could start.
    let mut shoulders = vec![None; n];
    let mut obs: Vec<Option<Obs>> = Vec::with_capacity(n);
    for f in 0..n {
        let (Some(s), Some(_)) = (shoulder_at(shoulder, markers, body, f), init[f].pose) else {
            // The analytic solve says why this frame cannot be fitted; keep its note.
            obs.push(None);
            continue;
        };
        shoulders[f] = Some(s);
        let local = |p: V3| mirror(body.to_body(&(p - s)));
        let shoulder_offset = if matches!(shoulder, ShoulderModel::Marker) {
            offset("shoulder")
        } else {
            0.0
        };
        let mut o = Obs {
            shoulder_offset,
            joints: Vec::new(),
            feathers: Vec::new(),
        };
        for (j, l) in ["elbow", "wrist", "manus"].iter().enumerate() {
            if let Some(p) = markers.get(l, f) {
                let sd = if trust(l) {
                    opts.marker_sd_m
                } else {
                    opts.unreliable_sd_m
                };
                o.joints.push((j, local(p), offset(l), 1.0 / sd));
            }
        }
        for (l, fname, frac) in &feather_markers {
            if let (Some(p), Some(fe)) = (markers.get(l, f), rig.feather(fname)) {
                o.feathers.push((
                    fe.bone,
                    fe.at,
                    local(p),
                    fe.length * frac,
                    1.0 / opts.feather_sd_m,
                ));
            }
        }
        obs.push(Some(o));
    }
    let limits = [
        rig.limits.elevation.map(f64::to_radians),
        rig.limits.protraction.map(f64::to_radians),
        [-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2],
        rig.limits.elbow.map(f64::to_radians),
        rig.limits.wrist.map(f64::to_radians),
        [-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2],
    ];
    let clamp = |c: &mut [f64; NP]| {
        for k in 0..NP {
            c[k] = c[k].clamp(limits[k][0], limits[k][1]);
        }
    };
    let mut out: Vec<FramePose> = init.to_vec();
    // Runs of consecutive frames with observations: smoothness links frames only within a run.
    let mut f = 0;
    while f < n {
        if obs[f].is_none() {
            f += 1;
            continue;
        }
        let start = f;
        while f < n && obs[f].is_some() {
            f += 1;
        }
        let run: Vec<usize> = (start..f).collect();
        let mut theta: Vec<[f64; NP]> = run
            .iter()
            .map(|&k| {
                let (Some(p), Some(s)) = (init[k].pose, shoulders[k]) else {
                    return [0.0; NP];
                };
                let l = |q: V3| mirror(body.to_body(&(q - s)));
                let mut c = chain_of(l(p.elbow), l(p.wrist), l(p.manus_tip)).to_array();
                clamp(&mut c);
                c
            })
            .collect();
        // A start that is not finite (a degenerate analytic pose) takes its neighbour's.
        for i in 0..theta.len() {
            if theta[i].iter().any(|v| !v.is_finite()) {
                theta[i] = if i > 0 { theta[i - 1] } else { [0.0; NP] };
                clamp(&mut theta[i]);
            }
        }
        let solved = solve_run(&run, &obs, lengths, body.fps(), opts, &mut theta, &clamp);
        if solved.is_err() || theta.iter().flatten().any(|v| !v.is_finite()) {
            // The run's markers do not pin the angles down: keep the analytic poses, and say so.
            for &k in &run {
                out[k].note =
                    Some("lsq found no unique solution here; the analytic pose is kept".into());
            }
            continue;
        }
        for (i, &k) in run.iter().enumerate() {
            let (Some(s), Some(o)) = (shoulders[k], &obs[k]) else {
                continue;
            };
            let ([e, w, m], n) = forward(&Chain::from_array(theta[i]), lengths);
            let sj = n * o.shoulder_offset;
            let world = |v: V3| s + body.from_body(&mirror(sj + v));
            let pose = Pose {
                shoulder: world(V3::zeros()),
                elbow: world(e),
                wrist: world(w),
                manus_tip: world(m),
            };
            let fp = &mut out[k];
            fp.residuals = crate::wing::pose::residuals(markers, &pose, k);
            // The analytic start's notes (a wrist moved into reach) do not apply to this pose.
            fp.note = None;
            fp.pose = Some(pose);
        }
    }
    Ok(out)
}

/// Gauss-Newton on one run of frames, with the smoothness term's banded coupling.
fn solve_run(
    run: &[usize],
    obs: &[Option<Obs>],
    lengths: [f64; 3],
    fps: f64,
    opts: &LsqOptions,
    theta: &mut [[f64; NP]],
    clamp: &dyn Fn(&mut [f64; NP]),
) -> Result<()> {
    let m = run.len();
    // Second differences per frame: acceleration * dt^2.
    let ws = 1.0 / (opts.acceleration_sd / (fps * fps));
    let ws2 = ws * ws;
    let mut r0 = Vec::new();
    let mut r1 = Vec::new();
    for _ in 0..opts.iterations {
        let mut band = Band::new(m * NP, 3 * NP - 1);
        let mut g = vec![0.0; m * NP];
        for (i, &k) in run.iter().enumerate() {
            let Some(o) = &obs[k] else { continue };
            residuals(&theta[i], lengths, o, &mut r0);
            // Forward differences: the residuals are smooth, and 6 extra evaluations a frame
            // cost less than the algebra of analytic derivatives through the chain.
            let mut jac = vec![[0.0; NP]; r0.len()];
            for p in 0..NP {
                let h = 1e-7;
                let mut t = theta[i];
                t[p] += h;
                residuals(&t, lengths, o, &mut r1);
                for (row, (a, b)) in jac.iter_mut().zip(r1.iter().zip(&r0)) {
                    row[p] = (a - b) / h;
                }
            }
            if r0
                .iter()
                .chain(jac.iter().flatten())
                .any(|v| !v.is_finite())
            {
                // A degenerate frame (markers on top of each other): the smoothness term carries it.
                continue;
            }
            for a in 0..NP {
                for b in a..NP {
                    let v: f64 = jac.iter().map(|row| row[a] * row[b]).sum();
                    band.add(i * NP + a, i * NP + b, v);
                }
                g[i * NP + a] -= jac.iter().zip(&r0).map(|(row, r)| row[a] * r).sum::<f64>();
            }
        }
        // Smoothness: ws^2 |theta[i-1] - 2 theta[i] + theta[i+1]|^2 for each interior frame.
        for i in 1..m.saturating_sub(1) {
            let idx = [i - 1, i, i + 1];
            let coef = [1.0, -2.0, 1.0];
            for p in 0..NP {
                let d: f64 = (0..3).map(|q| coef[q] * theta[idx[q]][p]).sum();
                for a in 0..3 {
                    g[idx[a] * NP + p] -= ws2 * coef[a] * d;
                    for b in a..3 {
                        band.add(idx[a] * NP + p, idx[b] * NP + p, ws2 * coef[a] * coef[b]);
                    }
                }
            }
        }
        // A little damping keeps steps sane where a frame's markers barely constrain an angle.
        for j in 0..m * NP {
            band.add(j, j, 1e-6);
        }
        let chol = band.factor()?;
        chol.solve(&mut g);
        let mut step = 0.0f64;
        for i in 0..m {
            for p in 0..NP {
                theta[i][p] += g[i * NP + p];
                step = step.max(g[i * NP + p].abs());
            }
            clamp(&mut theta[i]);
        }
        if step < 1e-9 {
            break;
        }
    }
    Ok(())
}
