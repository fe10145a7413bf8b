//! The fit's accuracy on birds its model did not make (`synth::independent`): markers 1-5 mm off
//! their joints in random directions, a manus marker anywhere on the distal 40% of the manus, bent
//! and deviated feathers, skin slide, travelling and wind-tunnel flight, 0.5 px noise. Figures
//! are printed (`cargo test --release -p wingfit-core --test fit_independent -- --nocapture`);
//! the bounds are what the fit achieves, with a margin, and what a user may count on.

use std::collections::BTreeMap;
use std::path::Path;

use wingfit_core::V3;
use wingfit_core::capture::Provenance;
use wingfit_core::capture::reconstruct;
use wingfit_core::capture::{FillOptions, fill_gaps};
use wingfit_core::progress::Silent;
use wingfit_core::session::Solver;
use wingfit_core::synth::independent::{IndependentBird, IndependentOptions, fly};
use wingfit_core::wing::Markers;
use wingfit_core::wing::{FitOptions, FitResult, fit};
use wingfit_core::wing::{JointStatus, Pose, dorsal};
use wingfit_core::wing::{Offset, Rig, Side};

fn rig() -> Rig {
    Rig::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../rigs/red_winged_blackbird.toml"))
        .unwrap()
}

struct Case {
    name: String,
    bird: IndependentBird,
    markers: Markers,
    fit: FitResult,
}

fn case(seed: u64, wind_tunnel: bool, solver: Solver) -> Case {
    case_with(seed, wind_tunnel, solver, |_, _| {})
}

/// A case fitted with the rig as `adjust` leaves it, given what the seed drew.
fn case_with(
    seed: u64,
    wind_tunnel: bool,
    solver: Solver,
    adjust: impl Fn(&mut Rig, &IndependentBird),
) -> Case {
    case_on(rig(), seed, wind_tunnel, solver, adjust)
}

/// A bird wearing `rig`'s markers, fitted with `rig` as `adjust` leaves it.
fn case_on(
    mut rig: Rig,
    seed: u64,
    wind_tunnel: bool,
    solver: Solver,
    adjust: impl Fn(&mut Rig, &IndependentBird),
) -> Case {
    let bird = fly(
        &rig,
        &IndependentOptions {
            seed,
            wind_tunnel,
            ..Default::default()
        },
    );
    adjust(&mut rig, &bird);
    let markers = markers_of(&bird);
    let fit = fit(
        &rig,
        &markers,
        V3::z(),
        500.0,
        &options(wind_tunnel, solver),
        &Silent,
    )
    .unwrap();
    Case {
        name: format!(
            "seed {seed} {}",
            if wind_tunnel {
                "wind tunnel"
            } else {
                "travelling"
            }
        ),
        bird,
        markers,
        fit,
    }
}

/// The bird's markers as `wingfit run` makes them from its 2D points.
fn markers_of(bird: &IndependentBird) -> Markers {
    let mut xy = bird.bird.xypts.clone();
    // As `wingfit synth` writes the session: gaps up to 30 frames filled, p = 0.5.
    let fill = FillOptions {
        max_gap: 30,
        smooth: Some(0.5),
        replace_measured: true,
        ..Default::default()
    };
    fill_gaps(&mut xy, &fill, &Silent).unwrap();
    let recon = reconstruct(&bird.bird.cameras, &xy, &Silent).unwrap();
    let map: BTreeMap<String, String> = recon
        .point_names
        .iter()
        .map(|n| (n.clone(), n.clone()))
        .collect();
    Markers::from_tracks(&recon, &map).unwrap()
}

fn options(wind_tunnel: bool, solver: Solver) -> FitOptions {
    FitOptions {
        forward: wind_tunnel.then(V3::x),
        ..FitOptions::new(solver, Side::Right)
    }
}

fn cases(solver: Solver) -> Vec<Case> {
    (1..=3)
        .flat_map(|seed| [case(seed, false, solver), case(seed, true, solver)])
        .collect()
}

/// RMS and max distance of the fitted joint `k` from the truth, and the raw marker's RMS from it.
fn joint_errors(c: &Case, k: usize) -> (f64, f64, f64) {
    errors_of(&c.fit, c, k)
}

/// `joint_errors` of another fit of the case's markers.
fn errors_of(fit: &FitResult, c: &Case, k: usize) -> (f64, f64, f64) {
    let landmark = ["shoulder", "elbow", "wrist"][k];
    let truth = &c.bird.bird.truth.poses;
    let (mut se, mut max, mut n) = (0.0, 0.0f64, 0);
    let (mut raw, mut nr) = (0.0, 0);
    for (f, fr) in fit.frames.iter().enumerate() {
        let t = truth[f].joints()[k];
        if let Some(p) = fr.pose {
            let d = (p.joints()[k] - t).norm();
            se += d * d;
            max = max.max(d);
            n += 1;
        }
        if let Some(m) = c.markers.get(landmark, f) {
            raw += (m - t).norm_squared();
            nr += 1;
        }
    }
    ((se / n as f64).sqrt(), max, (raw / nr.max(1) as f64).sqrt())
}

/// Each case's shoulder, elbow and wrist: at most `max_rms_m` RMS and `max_max_m` in any frame
/// from the truth, and at most `over_marker_m` RMS worse than the joint's own raw marker.
fn check(cases: Vec<Case>, label: &str, max_rms_m: f64, max_max_m: f64, over_marker_m: f64) {
    for c in cases {
        let mut line = format!("{label} {}:", c.name);
        for k in 0..3 {
            let (rms, max, raw) = joint_errors(&c, k);
            line += &format!(
                " {} {:.2} mm RMS (max {:.2}; its marker {:.2})",
                ["shoulder", "elbow", "wrist"][k],
                rms * 1e3,
                max * 1e3,
                raw * 1e3
            );
            assert!(
                rms <= max_rms_m && max <= max_max_m && rms <= raw + over_marker_m,
                "{line}: the {} is {:.2} mm RMS, max {:.2} mm, its marker {:.2} mm",
                ["shoulder", "elbow", "wrist"][k],
                rms * 1e3,
                max * 1e3,
                raw * 1e3
            );
        }
        println!("{line}");
    }
}

#[test]
fn lsq_places_the_joints_of_a_bird_it_did_not_make() {
    // Measured: shoulder 0.6-2.5, elbow 0.9-1.9, wrist 1.1-4.5 mm RMS over the six takes; max
    // 5.4 mm. The raw markers: 1.3-4.7 mm; lsq is closer than them for 15 of the 18, and further
    // by 0.03, 0.3 and 0.8 mm for the other three. What is left is the part of each marker's
    // offset the data cannot see: along an elbow's or wrist's hinge axis (the arm plane's
    // normal) a marker's offset moves no marker relative to another, so the fit keeps it at the
    // rig's nominal one, 1 mm ventral; seed 2's wrist marker sits 2.8 mm dorsal, and its wrist
    // stays 4.5 mm off (`the_joints_follow_when_the_offsets_are_known` gives the fit the offsets).
    check(cases(Solver::Lsq), "Lsq", 0.005, 0.006, 0.001);
}

#[test]
fn the_joints_follow_when_the_offsets_are_known() {
    // The same birds, with the rig told each joint marker's true offset (SD 0.2 mm): the elbow
    // and wrist come within 0.6-1.9 mm RMS (measured), and the misses above are the offsets'.
    // The shoulder is the elbow marker's centre of rotation either way, so it is not bounded here.
    let told = |rig: &mut Rig, bird: &IndependentBird| {
        for m in rig.markers.iter_mut() {
            if let Some(d) = bird
                .drawn
                .markers
                .iter()
                .find(|d| d.landmark == m.landmark && d.along.is_none())
            {
                m.offset = Offset::Vector(d.offset_m);
                m.offset_sd = Some(0.0002);
            }
        }
    };
    for seed in 1..=3 {
        for wind_tunnel in [false, true] {
            let c = case_with(seed, wind_tunnel, Solver::Lsq, told);
            let [(e, _, _), (w, _, _)] = [1, 2].map(|k| joint_errors(&c, k));
            println!(
                "offsets told, {}: elbow {:.2} wrist {:.2} mm RMS",
                c.name,
                e * 1e3,
                w * 1e3
            );
            assert!(e <= 0.0025 && w <= 0.0025, "{}: {e} {w}", c.name);
        }
    }
}

#[test]
fn markers_the_rig_declares_are_fitted_like_its_own() {
    // A rig of one's own: a marker half-way along the forearm and one on the humerus, names the
    // study never used, with offsets the rig does not know (SD 5 mm). The bird wears them 1-5 mm
    // off the bone's axis, near (within 5% of the bone) where the rig says; the fit must find
    // their offsets and place the joints no worse than without them. Measured, wind tunnel,
    // seeds 1-3: fitted markers 0.6-0.8 mm RMS from the measured, offsets 0.2-0.9 mm off the
    // drawn ones, joints 0.8-1.6 mm RMS (0.8-2.0 without the two markers).
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../rigs/red_winged_blackbird.toml"),
    )
    .unwrap()
        + "\n[[markers]]\nlandmark = \"forearm_mid\"\non = \"forearm\"\nat = 0.5\noffset_sd = 0.005\n\
           \n[[markers]]\nlandmark = \"humerus_mid\"\non = \"humerus\"\nat = 0.6\noffset_sd = 0.005\n";
    let path = dir.path().join("own.toml");
    std::fs::write(&path, text).unwrap();
    let own = Rig::load(&path).unwrap();
    assert!(own.knows("forearm_mid") && own.knows("humerus_mid_dorsal") && !own.knows("knee"));
    for seed in 1..=3 {
        let c = case_on(own.clone(), seed, true, Solver::Lsq, |_, _| {});
        // The same bird and markers, fitted with the study's rig, which ignores the two.
        let study = fit(
            &rig(),
            &c.markers,
            V3::z(),
            500.0,
            &options(true, Solver::Lsq),
            &Silent,
        )
        .unwrap();
        let mut line = format!("own markers, {}:", c.name);
        for l in ["forearm_mid", "humerus_mid"] {
            let r = c
                .fit
                .marker_residuals
                .iter()
                .find(|r| r.landmark == l)
                .unwrap_or_else(|| panic!("{l} has no residual"));
            let fitted = r.smoothed.or(r.measured).unwrap().rms_m;
            let drawn = c
                .bird
                .drawn
                .markers
                .iter()
                .find(|d| d.landmark == l)
                .unwrap();
            let est = V3::from(r.offset_m.unwrap());
            let truth = V3::from(drawn.offset_m);
            // The bone's axis carries the draw's along-the-bone jitter, not the offset.
            let square = |v: V3| V3::new(0.0, v.y, v.z);
            let miss = (square(est) - square(truth)).norm();
            line += &format!(
                " {l}: fitted {:.2} mm RMS from its marker, offset {:.2} mm off the drawn {:.2};",
                fitted * 1e3,
                miss * 1e3,
                truth.norm() * 1e3
            );
            assert!(fitted <= 0.002 && miss <= 0.0015, "{line}");
        }
        for k in 0..3 {
            let (with, _, _) = joint_errors(&c, k);
            let (without, _, _) = errors_of(&study, &c, k);
            line += &format!(
                " joint {k} {:.2} mm (without {:.2});",
                with * 1e3,
                without * 1e3
            );
            assert!(with <= without + 0.0005, "{line}");
        }
        println!("{line}");
    }
}

#[test]
fn analytic_places_the_joints_of_a_bird_it_did_not_make() {
    // Measured: shoulder 1.4-4.6, elbow 1.6-3.0, wrist 1.0-4.6 mm RMS; max 6.7 mm: one frame at a
    // time, with the rig's nominal offsets.
    check(cases(Solver::Analytic), "Analytic", 0.005, 0.0085, 0.002);
}

#[test]
fn every_frame_the_markers_allow_is_fitted_and_none_is_nan() {
    for c in cases(Solver::Lsq) {
        let xy = &c.bird.bird.xypts;
        let seen = |l: &str, f: usize| {
            let p = xy.point_names.iter().position(|n| n == l).unwrap();
            (0..xy.n_cameras)
                .filter(|&cam| xy.provenance(p, cam, f) == Provenance::Measured)
                .count()
                >= 2
        };
        let report = c.fit.report(&c.markers);
        let unfitted: Vec<usize> = report
            .unfitted
            .iter()
            .flat_map(|u| u.frames.iter().copied())
            .collect();
        for (f, fr) in c.fit.frames.iter().enumerate() {
            if ["shoulder", "elbow", "wrist"].iter().all(|l| seen(l, f)) {
                assert!(
                    fr.pose.is_some(),
                    "{}: frame {f} is seen but not fitted",
                    c.name
                );
            }
            match fr.pose {
                Some(p) => assert!(
                    p.joints().iter().all(|j| j.iter().all(|v| v.is_finite())),
                    "{}: frame {f} has a NaN joint",
                    c.name
                ),
                None => assert!(unfitted.contains(&f), "{}: frame {f} is not listed", c.name),
            }
            if fr.pose.is_some() {
                assert!(fr.status[0] != JointStatus::Unfitted);
            }
        }
        let json = serde_json::to_string(&report).unwrap();
        assert!(
            !json.contains("null") && !json.contains("NaN"),
            "{}: {json}",
            c.name
        );
    }
}

/// The angle between two frames' dorsal normals, degrees.
fn turn(a: &Pose, b: &Pose) -> f64 {
    match (dorsal(a, Side::Right), dorsal(b, Side::Right)) {
        (Some(x), Some(y)) => x.dot(&y).clamp(-1.0, 1.0).acos().to_degrees(),
        _ => 0.0,
    }
}

#[test]
fn the_arm_plane_never_flips_where_the_wing_passes_vertical() {
    for c in cases(Solver::Lsq) {
        let truth = &c.bird.bird.truth.poses;
        // The generator's wing plane passes vertical twice a beat (its own test checks that).
        let mut worst = 0.0f64;
        for f in 1..truth.len() {
            let (Some(a), Some(b)) = (c.fit.frames[f - 1].pose, c.fit.frames[f].pose) else {
                continue;
            };
            let excess = turn(&a, &b) - turn(&truth[f - 1], &truth[f]);
            worst = worst.max(excess);
        }
        println!(
            "{}: the fitted arm plane turns at most {worst:.1} deg more than the truth's between frames",
            c.name
        );
        // Measured: at most 1.6 degrees. A sign flip turns the plane by about 180 degrees in one
        // frame, or rolls it over in a few where the arm is nearly straight (53 degrees a frame
        // on seed 2's wind tunnel before the lsq start took its arm from the markers and its
        // side from the nearest bent frame).
        assert!(worst < 10.0, "{}: the plane turned {worst:.1} deg", c.name);
    }
}

#[test]
fn marked_feathers_reach_their_markers() {
    for c in cases(Solver::Lsq) {
        for r in c
            .fit
            .marker_residuals
            .iter()
            .filter(|r| r.kind == "feather" && r.landmark.ends_with("_tip"))
        {
            let d = r
                .smoothed
                .or(r.measured)
                .expect("a marked feather was fitted");
            println!(
                "{}: {} tip {:.2} mm median from its marker",
                c.name,
                r.landmark,
                d.median_m * 1e3
            );
            assert!(
                d.median_m <= 0.003,
                "{}: {} {:.2} mm",
                c.name,
                r.landmark,
                d.median_m * 1e3
            );
        }
    }
}

#[test]
fn a_take_the_solver_cannot_fit_in_part_lists_every_frame_it_leaves() {
    let c = case(1, false, Solver::Lsq);
    let mut m = c.markers.clone();
    let (pos, prov) = m.series("wrist");
    let (mut pos, mut prov) = (pos.to_vec(), prov.to_vec());
    let (s, _) = m.series("shoulder");
    let s = s.to_vec();
    for f in 0..pos.len() {
        // A short gap (carried), a long one (left unfitted), and a wrist on its shoulder
        // (degenerate: no arm to place).
        if (20..25).contains(&f) || (60..110).contains(&f) {
            pos[f] = None;
            prov[f] = Provenance::Missing;
        } else if (130..133).contains(&f) {
            pos[f] = s[f];
        }
    }
    m.insert("wrist", pos, prov);
    let opts = FitOptions::new(Solver::Lsq, Side::Right);
    let r = fit(&rig(), &m, V3::z(), 500.0, &opts, &Silent).unwrap();
    let report = r.report(&m);
    let unfitted: Vec<usize> = report
        .unfitted
        .iter()
        .flat_map(|u| u.frames.iter().copied())
        .collect();
    for (f, fr) in r.frames.iter().enumerate() {
        match fr.pose {
            Some(p) => assert!(
                p.joints().iter().all(|j| j.iter().all(|v| v.is_finite())),
                "frame {f}"
            ),
            None => assert!(
                unfitted.contains(&f),
                "frame {f} is neither fitted nor listed"
            ),
        }
    }
    assert!(
        (60..110).all(|f| unfitted.contains(&f)),
        "{:?}",
        report.unfitted
    );
    assert!((20..25).all(|f| r.frames[f].status[2] == JointStatus::Carried));
    assert!(report.carried_frames >= 5);
    let json = serde_json::to_string(&report).unwrap();
    assert!(!json.contains("null") && !json.contains("NaN"), "{json}");
}

#[test]
fn a_wind_tunnel_bird_given_no_axis_faces_where_its_arm_says() {
    // No [body] forward, no hip marker, no travel: forward comes from the arm's reading
    // (`wing::facing`), on birds the fit's model did not make. The truth faces +x; measured
    // through `wingfit run`: 3.8-7.3 degrees off it, the elbow behind in 73-100% of frames.
    for seed in 1..=3 {
        let c = case(seed, true, Solver::Analytic);
        let free = fit(
            &rig(),
            &c.markers,
            V3::z(),
            500.0,
            &FitOptions::new(Solver::Analytic, Side::Right),
            &Silent,
        )
        .unwrap();
        let body = &free.body;
        let off = V3::from(body.forward).dot(&V3::x()).acos().to_degrees();
        println!(
            "{}: forward from the {}, {off:.1} deg off +x",
            c.name, body.forward_source
        );
        assert_eq!(body.forward_source, "arm", "{}", c.name);
        assert!(off < 12.0, "{}: {off} deg", c.name);
        assert!(
            free.warnings
                .iter()
                .any(|w| w.contains("[body] forward = \"+x\""))
        );
    }
}

#[test]
fn a_long_take_fitted_from_a_sample_of_its_frames() {
    // A take longer than `lsq_sample_frames` fits its lengths and offsets on that many frames,
    // then every frame with them held: its joints are as close to the truth as the whole take
    // solved at once. Measured, a quarter of 16,000 frames: shoulder 0.81 against 0.86, elbow
    // 1.10 against 1.21, wrist 1.28 against 1.24 mm RMS; the offsets, which the markers tell
    // only to about their prior's millimetre, differ enough to move a pose by up to 2.4 mm.
    let rig = rig();
    let bird = fly(
        &rig,
        &IndependentOptions {
            seed: 4,
            wind_tunnel: true,
            n_frames: 16_000,
            ..Default::default()
        },
    );
    let markers = markers_of(&bird);
    let fit_with = |sample: usize| {
        let opts = FitOptions {
            lsq_sample_frames: sample,
            ..options(true, Solver::Lsq)
        };
        fit(&rig, &markers, V3::z(), 500.0, &opts, &Silent).unwrap()
    };
    let (sampled, whole) = (fit_with(4096), fit_with(usize::MAX));
    let case = Case {
        name: "seed 4 wind tunnel, 16,000 frames".into(),
        bird,
        markers,
        fit: whole,
    };
    let mut moved = 0.0f64;
    for (a, b) in sampled.frames.iter().zip(&case.fit.frames) {
        assert_eq!(a.pose.is_some(), b.pose.is_some());
        if let (Some(a), Some(b)) = (a.pose, b.pose) {
            for (x, y) in a.joints().iter().zip(b.joints()) {
                moved = moved.max((x - y).norm());
            }
        }
    }
    // Solved otherwise, so not the same poses.
    assert!(moved > 0.0, "the sampled solve gave the whole take's poses");
    for k in 0..3 {
        let (whole, _, raw) = joint_errors(&case, k);
        let (part, max, _) = errors_of(&sampled, &case, k);
        println!(
            "{}: {} {:.3} mm RMS from a sample (max {:.2}), {:.3} mm solved whole, its marker {:.2}; poses moved {:.2} mm at most",
            case.name,
            ["shoulder", "elbow", "wrist"][k],
            part * 1e3,
            max * 1e3,
            whole * 1e3,
            raw * 1e3,
            moved * 1e3
        );
        assert!(
            part <= whole + 2e-4,
            "{} {}: {part} m RMS from a sample, {whole} m whole",
            case.name,
            ["shoulder", "elbow", "wrist"][k]
        );
    }
}
