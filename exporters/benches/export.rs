//! Speed targets on the 2-core reference machine: 5,000 fitted frames to glb in under 100 ms
//! (issue 4), and the capture report of a 5,000-frame fit, read and rendered, in under 1 s
//! (issue 15). Run with `cargo bench -p wingfit-export`.

use std::collections::BTreeMap;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use wingfit_core::V3;
use wingfit_core::formats::fit_dir;
use wingfit_core::progress::Silent;
use wingfit_core::session::Solver;
use wingfit_core::synth::Filming;
use wingfit_core::synth::bird::{BirdOptions, fly};
use wingfit_core::wing::Markers;
use wingfit_core::wing::{FitOptions, fit};
use wingfit_core::wing::{Rig, Side};
use wingfit_export::interchange::gltf;
use wingfit_export::scene::fitdir::FitDir;
use wingfit_export::scene::skeleton;

fn bench_export(c: &mut Criterion) {
    let rig_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../rigs/red_winged_blackbird.toml");
    let rig = Rig::load(&rig_path).expect("rig");
    // The true markers of a 5,000-frame flight (the cameras would lose the bird after 1 m).
    let bird = fly(
        &rig,
        &BirdOptions {
            n_frames: 5000,
            filming: Filming {
                occlusion: 0.0,
                ..Filming::default()
            },
            ..Default::default()
        },
    );
    let t = &bird.truth.markers;
    let map: BTreeMap<String, String> = t
        .point_names
        .iter()
        .map(|n| (n.clone(), n.clone()))
        .collect();
    let markers = Markers::from_tracks(t, &map).expect("markers");
    let r = fit(
        &rig,
        &markers,
        V3::new(0.0, 0.0, 1.0),
        500.0,
        &FitOptions::new(Solver::Analytic, Side::Right),
        &Silent,
    )
    .expect("fit");
    let dir = tempfile::tempdir().expect("temp dir");
    let d = dir.path();
    let write = |name: &str, f: &dyn Fn(&mut Vec<u8>) -> std::io::Result<()>| {
        let mut buf = Vec::new();
        f(&mut buf).expect("render");
        std::fs::write(d.join(name), buf).expect("write");
    };
    write("joints.csv", &|w| {
        fit_dir::write_joints(w, 500.0, &r.frames)
    });
    write("feathers.csv", &|w| {
        fit_dir::write_feathers(w, 500.0, &rig, &r.feathers)
    });
    write("markers.csv", &|w| {
        fit_dir::write_markers(w, 500.0, &markers)
    });
    write("kinematics.csv", &|w| {
        fit_dir::write_kinematics(w, 500.0, &r.angles)
    });
    write("mesh.csv", &|w| fit_dir::write_mesh(w, 500.0, &r.mesh));
    std::fs::copy(&rig_path, d.join("rig.toml")).expect("rig copy");
    let report = serde_json::to_string(&r.report(&markers)).expect("report");
    std::fs::write(d.join("report.json"), report).expect("report");
    let fitdir = FitDir::read(d).expect("fit dir");
    let mut g = c.benchmark_group("export");
    g.sample_size(20);
    g.bench_function("glb of 5,000 frames", |b| {
        b.iter(|| {
            let sk = skeleton::build(&fitdir, skeleton::Axes::YUp).expect("skeleton");
            gltf::to_glb(&fitdir, &sk, &Default::default()).expect("glb")
        })
    });
    g.bench_function("report of 5,000 frames", |b| {
        b.iter(|| {
            let data = wingfit_export::report::ReportData::of_fit(
                wingfit_export::report::Fit::Own(Box::new(FitDir::read(d).expect("fit dir"))),
                d,
            )
            .expect("report data");
            wingfit_export::report::render(&data, &[], None).expect("report")
        })
    });
    g.finish();
}

criterion_group!(benches, bench_export);
criterion_main!(benches);
