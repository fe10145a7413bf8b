//! The independent synthetic bird: its anatomy, markers, feathers, flight and cameras hold what its
//! generator promises, and its truth is made without the fit's code.

use std::collections::BTreeMap;
use std::path::Path;

use wingfit_core::V3;
use wingfit_core::capture::reconstruct;
use wingfit_core::progress::Silent;
use wingfit_core::synth::independent::{
    IndependentBird, IndependentOptions, JOINT_OFFSET_M, MANUS_ALONG, fly,
};
use wingfit_core::wing::Pose;
use wingfit_core::wing::angles;
use wingfit_core::wing::{BoneName, Rig, Side};

fn rig() -> Rig {
    Rig::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../rigs/red_winged_blackbird.toml"))
        .unwrap()
}

fn bird(seed: u64, side: Side, wind_tunnel: bool) -> IndependentBird {
    fly(
        &rig(),
        &IndependentOptions {
            seed,
            side,
            wind_tunnel,
            ..Default::default()
        },
    )
}

/// Every combination the tests sweep: three seeds, both sides, travelling and wind tunnel.
fn birds() -> Vec<(String, IndependentBird)> {
    let mut v = Vec::new();
    for seed in 1..=3 {
        for side in [Side::Right, Side::Left] {
            for wt in [false, true] {
                v.push((
                    format!("seed {seed} {side:?} wind_tunnel={wt}"),
                    bird(seed, side, wt),
                ));
            }
        }
    }
    v
}

fn marker(b: &IndependentBird, name: &str, f: usize) -> Option<V3> {
    let k = b
        .bird
        .truth
        .markers
        .point_names
        .iter()
        .position(|n| n == name)?;
    Some(V3::from(b.bird.truth.markers.get(k, f).xyz))
}

const SLIDE: f64 = 0.0005;

#[test]
fn bone_lengths_are_constant() {
    let r = rig();
    let [lh, lf, lm] = BoneName::ALL.map(|b| r.bones.get(b).length);
    for (what, b) in birds() {
        for p in &b.bird.truth.poses {
            let d = [
                (p.elbow - p.shoulder).norm() - lh,
                (p.wrist - p.elbow).norm() - lf,
                (p.manus_tip - p.wrist).norm() - lm,
            ];
            assert!(d.iter().all(|e| e.abs() < 1e-9), "{what}: {d:?}");
        }
    }
}

#[test]
fn elbow_never_straightens_and_the_stroke_has_its_ranges() {
    for (what, b) in birds() {
        let a = &b.bird.truth.angles;
        let range = |g: fn(&wingfit_core::wing::Angles) -> f64| {
            let v: Vec<f64> = a.iter().map(g).collect();
            (
                v.iter().cloned().fold(f64::MAX, f64::min),
                v.iter().cloned().fold(f64::MIN, f64::max),
            )
        };
        let el = range(|a| a.elevation_deg);
        let elbow = range(|a| a.elbow_deg);
        let wrist = range(|a| a.wrist_deg);
        assert!(
            elbow.1 <= 165.0 + 1e-9 && elbow.0 >= 105.0,
            "{what}: elbow {elbow:?}"
        );
        assert!(elbow.1 - elbow.0 > 30.0, "{what}: elbow {elbow:?}");
        assert!(
            wrist.0 >= 115.0 && wrist.1 <= 170.0 + 1e-9,
            "{what}: wrist {wrist:?}"
        );
        assert!(
            el.0 < -25.0 && el.1 > 30.0 && el.1 - el.0 > 65.0,
            "{what}: elevation {el:?}"
        );
        // Extended in the downstroke, flexed in the upstroke: the elbow is straighter while the
        // wrist descends relative to the body.
        let t = &b.bird.truth;
        let (mut down, mut upst) = (Vec::new(), Vec::new());
        let h = |g: usize| t.body.frozen(&t.poses[g].wrist, g).z;
        for (f, af) in a.iter().enumerate().skip(1) {
            if h(f) < h(f - 1) {
                down.push(af.elbow_deg);
            } else {
                upst.push(af.elbow_deg);
            }
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        assert!(
            mean(&down) > mean(&upst) + 10.0,
            "{what}: elbow {} in the downstroke, {} in the upstroke",
            mean(&down),
            mean(&upst)
        );
    }
}

#[test]
fn truth_angles_agree_with_the_fits_definitions() {
    // Two codes for one definition: this generator's and the one the fit reports with.
    for (what, b) in birds() {
        let t = &b.bird.truth;
        for (p, a) in t.poses.iter().zip(&t.angles) {
            let side = if what.contains("Left") {
                Side::Left
            } else {
                Side::Right
            };
            let w = angles(p, &t.body, side);
            let d = [
                a.elevation_deg - w.elevation_deg,
                a.protraction_deg - w.protraction_deg,
                a.elbow_deg - w.elbow_deg,
                a.wrist_deg - w.wrist_deg,
            ];
            assert!(d.iter().all(|e| e.abs() < 1e-6), "{what}: {d:?}");
        }
    }
}

#[test]
fn joint_markers_sit_1_to_5_mm_off_their_joints() {
    for (what, b) in birds() {
        let t = &b.bird.truth;
        for (l, joint) in [
            ("shoulder", (|p: &Pose| p.shoulder) as fn(&Pose) -> V3),
            ("elbow", |p| p.elbow),
            ("wrist", |p| p.wrist),
        ] {
            let drawn = b.drawn.markers.iter().find(|m| m.landmark == l).unwrap();
            assert!(
                (JOINT_OFFSET_M[0]..=JOINT_OFFSET_M[1]).contains(&drawn.distance_m),
                "{what}: {l} drawn {}",
                drawn.distance_m
            );
            for (f, p) in t.poses.iter().enumerate() {
                let d = (marker(&b, l, f).unwrap() - joint(p)).norm();
                assert!(
                    (JOINT_OFFSET_M[0] - SLIDE..=JOINT_OFFSET_M[1] + SLIDE).contains(&d),
                    "{what}: {l} {d} m off in frame {f}"
                );
                // Constant in its bone's frame up to the slide.
                assert!((d - drawn.distance_m).abs() <= SLIDE + 1e-12, "{what}: {l}");
            }
        }
    }
}

#[test]
fn manus_marker_lies_60_to_100_percent_along_the_manus() {
    let lm = rig().bones.manus.length;
    let mut seen = Vec::new();
    for (what, b) in birds() {
        let drawn = b
            .drawn
            .markers
            .iter()
            .find(|m| m.landmark == "manus")
            .unwrap();
        let along = drawn.along.unwrap();
        seen.push(along);
        for (f, p) in b.bird.truth.poses.iter().enumerate() {
            let axis = (p.manus_tip - p.wrist) / lm;
            let v = marker(&b, "manus", f).unwrap() - p.wrist;
            let u = v.dot(&axis) / lm;
            let off = (v - axis * v.dot(&axis)).norm();
            assert!(
                (MANUS_ALONG[0] - SLIDE / lm..=MANUS_ALONG[1] + SLIDE / lm).contains(&u),
                "{what}: {u} along in frame {f}"
            );
            assert!(
                (u - along).abs() <= SLIDE / lm + 1e-12,
                "{what}: {u} vs {along}"
            );
            assert!(
                (JOINT_OFFSET_M[0] - SLIDE..=JOINT_OFFSET_M[1] + SLIDE).contains(&off),
                "{what}: {off} m off the axis"
            );
        }
    }
    println!("manus marker along the manus, per seed/side/mode: {seen:.3?}");
}

#[test]
fn feathers_bend_deviate_from_the_fan_and_keep_their_length() {
    let r = rig();
    let mut worst_fan_gap = f64::MAX;
    let mut worst_bend_gap = f64::MAX;
    let mut bends = (f64::MAX, f64::MIN);
    let mut fan_gaps = Vec::new();
    for (what, b) in birds() {
        let t = &b.bird.truth;
        for (f, shafts) in b.shafts.iter().enumerate() {
            assert_eq!(shafts.len(), r.feathers.len());
            for (i, (sh, fe)) in shafts.iter().zip(&r.feathers).enumerate() {
                assert!((sh.length - fe.length).abs() < 1e-15);
                // Arc length of the drawn shaft, by a fine polyline.
                let n = 400;
                let arc: f64 = (0..n)
                    .map(|k| {
                        let s = |k: usize| sh.point(fe.length * k as f64 / n as f64);
                        (s(k + 1) - s(k)).norm()
                    })
                    .sum();
                assert!(
                    (arc - fe.length).abs() < 1e-7,
                    "{what}: {} arc {arc}",
                    fe.name
                );
                let tip = t.feathers[f][i];
                assert!((tip - sh.tip()).norm() < 1e-12);
                // Off the straight line along the fan rule's direction, and off the line along
                // its own base tangent: deviated and bent.
                let off_line = |from: V3, dir: V3| {
                    let v = tip - from;
                    (v - dir * v.dot(&dir)).norm()
                };
                let p = &t.poses[f];
                let rig_insertion = match fe.bone {
                    BoneName::Manus => p.wrist + (p.manus_tip - p.wrist) * fe.at,
                    _ => p.elbow + (p.wrist - p.elbow) * fe.at,
                };
                let fan_gap = off_line(rig_insertion, sh.fan);
                fan_gaps.push(fan_gap);
                worst_fan_gap = worst_fan_gap.min(fan_gap);
                let off_line = |dir: V3| off_line(sh.insertion, dir);
                worst_bend_gap = worst_bend_gap.min(off_line(sh.tangent));
                bends = (
                    bends.0.min(sh.bend_rad.to_degrees()),
                    bends.1.max(sh.bend_rad.to_degrees()),
                );
                assert!(
                    off_line(sh.tangent) > 1e-3,
                    "{what}: {} bent only {} m",
                    fe.name,
                    off_line(sh.tangent)
                );
                let dev = sh.tangent.dot(&sh.fan).clamp(-1.0, 1.0).acos().to_degrees();
                assert!(
                    dev <= 20.0 + 1e-9,
                    "{what}: {} {dev} deg off the fan",
                    fe.name
                );
            }
            for (l, name, frac) in [
                ("p9_tip", "p9", 1.0),
                ("p9_mid", "p9", 0.5),
                ("p4_tip", "p4", 1.0),
                ("p4_mid", "p4", 0.5),
                ("s2_tip", "s2", 1.0),
            ] {
                let i = r.feathers.iter().position(|x| x.name == name).unwrap();
                let sh = &shafts[i];
                let m = marker(&b, l, f).unwrap();
                assert!(
                    (m - sh.point(frac * sh.length)).norm() < 1e-12,
                    "{what}: {l}"
                );
            }
        }
        // Deviations are per feather and constant, drawn within 20 degrees of the fan together.
        for d in &b.drawn.feathers {
            assert!(d.yaw_deg.hypot(d.pitch_deg) <= 20.0, "{what}: {d:?}");
        }
        let yaws: Vec<f64> = b.drawn.feathers.iter().map(|d| d.yaw_deg).collect();
        assert!(yaws.iter().any(|y| y.abs() > 5.0), "{what}: {yaws:?}");
    }
    assert!(
        bends.0 >= 3.0 - 1e-9 && bends.1 <= 15.0,
        "bends {bends:?} deg"
    );
    fan_gaps.sort_by(f64::total_cmp);
    let median = fan_gaps[fan_gaps.len() / 2];
    assert!(
        worst_fan_gap > 0.0 && median > 0.005,
        "{median} m from the fan line"
    );
    println!(
        "feather tips off the straight line from the rig's insertion along the fan rule: median \
         {:.1} mm, least {:.2} mm; off their own base tangent by at least {:.2} mm; bends \
         {:.1}-{:.1} deg",
        median * 1e3,
        worst_fan_gap * 1e3,
        worst_bend_gap * 1e3,
        bends.0,
        bends.1
    );
}

#[test]
fn wing_plane_passes_through_vertical_every_beat() {
    let r = rig();
    for hz in [13.0, 15.0, 18.0] {
        for seed in 1..=3 {
            for side in [Side::Right, Side::Left] {
                let b = fly(
                    &r,
                    &IndependentOptions {
                        seed,
                        side,
                        frequency_hz: hz,
                        ..Default::default()
                    },
                );
                let t = &b.bird.truth;
                let up = V3::from(t.body.up);
                let vertical: Vec<f64> = t
                    .poses
                    .iter()
                    .map(|p| {
                        (p.elbow - p.shoulder)
                            .cross(&(p.wrist - p.elbow))
                            .normalize()
                            .dot(&up)
                    })
                    .collect();
                let period = (500.0 / hz).ceil() as usize;
                for start in 0..=vertical.len() - period {
                    let w = &vertical[start..start + period];
                    assert!(
                        w.windows(2).any(|p| p[0].signum() != p[1].signum()),
                        "{hz} Hz seed {seed} {side:?}: no sign change in frames {start}..{}",
                        start + period
                    );
                }
            }
        }
    }
}

#[test]
fn wind_tunnel_bird_holds_station_without_hip_markers() {
    for seed in 1..=3 {
        let b = bird(seed, Side::Right, true);
        let t = &b.bird.truth;
        assert!(t.body.speed_m_s.is_none() && !t.body.travels);
        assert_eq!(t.body.forward, [1.0, 0.0, 0.0]);
        let s0 = t.poses[0].shoulder;
        let travel = t
            .poses
            .iter()
            .map(|p| (p.shoulder - s0).norm())
            .fold(0.0, f64::max);
        assert!(travel < 0.010 && travel > 1e-4, "seed {seed}: {travel} m");
        for names in [&t.markers.point_names, &b.bird.xypts.point_names] {
            assert!(
                !names.iter().any(|n| n == "hip" || n == "ankle"),
                "{names:?}"
            );
            assert!(names.iter().any(|n| n == "shoulder"));
        }
        println!(
            "wind tunnel seed {seed}: the shoulder wanders {:.2} mm",
            travel * 1e3
        );
        // A travelling bird of the same seed carries the hip and covers over a metre.
        let b = bird(seed, Side::Right, false);
        let t = &b.bird.truth;
        assert!(t.markers.point_names.iter().any(|n| n == "hip"));
        let d = (t.poses.last().unwrap().shoulder - t.poses[0].shoulder).norm();
        assert!(d > 1.0, "{d}");
    }
}

#[test]
fn tracks_reproject_the_truth_within_the_noise() {
    for (what, b) in birds() {
        let bd = &b.bird;
        let (mut se, mut sum, mut n, mut total) = (0.0, 0.0, 0usize, 0usize);
        for p in 0..bd.xypts.n_points() {
            for (c, cam) in bd.cameras.iter().enumerate() {
                for f in 0..bd.xypts.n_frames {
                    total += 1;
                    let Some(uv) = bd.xypts.get(p, c, f) else {
                        continue;
                    };
                    let q = cam.project_raw(bd.truth.markers.get(p, f).xyz);
                    let (du, dv) = (uv[0] - q[0], uv[1] - q[1]);
                    se += du * du + dv * dv;
                    sum += du.hypot(dv);
                    n += 1;
                }
            }
        }
        let rms = (se / (2 * n) as f64).sqrt();
        let mean = sum / n as f64;
        assert!((rms - 0.5).abs() < 0.03, "{what}: {rms} px per coordinate");
        // A 2D Gaussian's mean distance is sigma sqrt(pi / 2).
        assert!(
            (mean - 0.5 * (std::f64::consts::PI / 2.0).sqrt()).abs() < 0.04,
            "{what}"
        );
        let present = n as f64 / total as f64;
        assert!(present > 0.8 && present < 1.0, "{what}: {present} present");
    }
}

/// Tracks as bits: NaN marks a missing sample, and NaN != NaN.
fn bits(b: &IndependentBird) -> (Vec<Option<[u64; 2]>>, Vec<[u64; 3]>) {
    let x = &b.bird.xypts;
    let m = &b.bird.truth.markers;
    let two = (0..x.n_points())
        .flat_map(|p| (0..x.n_cameras).flat_map(move |c| (0..x.n_frames).map(move |f| (p, c, f))))
        .map(|(p, c, f)| x.get(p, c, f).map(|uv| uv.map(f64::to_bits)))
        .collect();
    let three = (0..m.n_points())
        .flat_map(|p| m.series(p).iter().map(|s| s.xyz.map(f64::to_bits)))
        .collect();
    (two, three)
}

#[test]
fn same_seed_same_bird_other_seed_other_bird() {
    for wt in [false, true] {
        let a = bird(4, Side::Right, wt);
        let b = bird(4, Side::Right, wt);
        let c = bird(5, Side::Right, wt);
        assert_eq!(a.bird.xypts.point_names, b.bird.xypts.point_names);
        assert!(bits(&a) == bits(&b));
        assert_eq!(a.bird.truth.poses, b.bird.truth.poses);
        assert_eq!(a.bird.truth.feathers, b.bird.truth.feathers);
        let (ca, cc) = (bits(&a), bits(&c));
        assert!(ca.0 != cc.0 && ca.1 != cc.1);
        assert_ne!(a.bird.truth.poses, c.bird.truth.poses);
        assert_ne!(a.bird.truth.feathers, c.bird.truth.feathers);
    }
}

#[test]
fn truth_is_made_without_the_fits_code() {
    let src = include_str!("../src/synth/independent.rs");
    let code: String = src
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n");
    for banned in [
        "wing::feathers",
        "wing::nurbs",
        "wing::fit",
        "wing::lsq",
        "kinematics::angles",
        "kinematics::{",
        "pose::forward",
        "pose::Chain",
        "pose::{",
        "wing::markers",
        "synth::bird::fly",
        "wingfit_export",
    ] {
        assert!(!code.contains(banned), "the generator uses `{banned}`");
    }
}

/// The figures a fit of this bird is to be compared with: how far the raw markers sit from the
/// joints they stand for, before noise (the glue) and after triangulating the noisy tracks.
#[test]
fn raw_joint_markers_distance_to_their_joints() {
    for wt in [false, true] {
        for seed in 1..=3 {
            let b = bird(seed, Side::Right, wt);
            let t = &b.bird.truth;
            let recon = reconstruct(&b.bird.cameras, &b.bird.xypts, &Silent).unwrap();
            let mut line = BTreeMap::new();
            for (l, joint) in [
                ("shoulder", (|p: &Pose| p.shoulder) as fn(&Pose) -> V3),
                ("elbow", |p| p.elbow),
                ("wrist", |p| p.wrist),
                ("manus", |p| p.manus_tip),
            ] {
                let k = t.markers.point_names.iter().position(|n| n == l).unwrap();
                let rms = |get: &dyn Fn(usize) -> Option<V3>| {
                    let d: Vec<f64> = (0..t.poses.len())
                        .filter_map(|f| Some((get(f)? - joint(&t.poses[f])).norm_squared()))
                        .collect();
                    (d.iter().sum::<f64>() / d.len() as f64).sqrt() * 1e3
                };
                let glued = rms(&|f| Some(V3::from(t.markers.get(k, f).xyz)));
                let seen = rms(&|f| {
                    let s = recon.get(k, f);
                    s.is_present().then(|| V3::from(s.xyz))
                });
                line.insert(l, format!("{glued:.2} ({seen:.2} triangulated)"));
            }
            println!(
                "independent bird seed {seed}{}: marker to joint RMS, mm: {line:?}",
                if wt { " wind tunnel" } else { "" }
            );
        }
    }
}
