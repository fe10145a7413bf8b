//! Speed targets of the capture core (issue 2), on the 2-core reference machine:
//! - reconstruct 1,000,000 point-frames seen by 4 cameras in under 0.1 s;
//! - fill gaps in 1,000,000 2D samples in under 0.1 s.
//!
//! and, for issue 11 (headers parse in linear time), an xypts file of 50,000 points x 2 cameras
//! (200,000 columns, one row): 7.8 s before, when names were looked up one by one.
//!
//! Run with `cargo bench -p wingfit-core`.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wingfit_core::capture::reconstruct;
use wingfit_core::capture::{FillOptions, fill_gaps};
use wingfit_core::capture::{Provenance, Tracks2d};
use wingfit_core::progress::Silent;
use wingfit_core::synth::{random_cameras, random_points};

fn bench_reconstruct(c: &mut Criterion) {
    let cams = random_cameras(4, 1);
    let (n_points, n_frames) = (100, 10_000);
    let pts = random_points(n_points * n_frames, 2);
    let mut t = Tracks2d::new(
        (0..n_points).map(|p| format!("pt{}", p + 1)).collect(),
        4,
        n_frames,
    );
    for p in 0..n_points {
        for f in 0..n_frames {
            for (k, cam) in cams.iter().enumerate() {
                t.set(
                    p,
                    k,
                    f,
                    cam.dlt.project(pts[p * n_frames + f]),
                    Provenance::Measured,
                );
            }
        }
    }
    let mut g = c.benchmark_group("capture");
    g.sample_size(20);
    g.bench_function("reconstruct 1M point-frames x 4 cameras", |b| {
        b.iter(|| reconstruct(&cams, &t, &Silent).expect("reconstructs"))
    });
    g.finish();
}

fn bench_fill(c: &mut Criterion) {
    // 100 points x 2 cameras x 5,000 frames = 1,000,000 samples, about 8% of them in gaps.
    let (n_points, n_frames) = (100, 5_000);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut t = Tracks2d::new(
        (0..n_points).map(|p| format!("pt{}", p + 1)).collect(),
        2,
        n_frames,
    );
    for p in 0..n_points {
        for k in 0..2 {
            let phase: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
            for f in 0..n_frames {
                let a = 0.16 * f as f64 + phase;
                t.set(
                    p,
                    k,
                    f,
                    [600.0 + 200.0 * a.sin(), 500.0 + 150.0 * a.cos()],
                    Provenance::Measured,
                );
            }
            for _ in 0..60 {
                let s = rng.gen_range(1..n_frames - 20);
                for f in s..s + rng.gen_range(1..12) {
                    t.set(p, k, f, [f64::NAN; 2], Provenance::Missing);
                }
            }
        }
    }
    let opts = FillOptions {
        max_gap: 30,
        smooth: Some(0.9),
        ..Default::default()
    };
    let mut g = c.benchmark_group("capture");
    g.sample_size(20);
    g.bench_function("fill gaps in 1M samples (cubic)", |b| {
        b.iter_batched_ref(
            || t.clone(),
            |t| fill_gaps(t, &opts, &Silent).expect("fills"),
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

fn bench_wide_header(c: &mut Criterion) {
    let header: Vec<String> = (1..=50_000)
        .flat_map(|p| {
            (1..=2).flat_map(move |c| [format!("pt{p}_cam{c}_X"), format!("pt{p}_cam{c}_Y")])
        })
        .collect();
    let text = format!(
        "{}\n{}\n",
        header.join(","),
        vec!["1"; header.len()].join(",")
    );
    let path = std::path::Path::new("wide_xypts.csv");
    let mut g = c.benchmark_group("capture");
    g.sample_size(10);
    g.bench_function("read an xypts of 50,000 points", |b| {
        b.iter(|| {
            wingfit_core::formats::with_bytes(path, text.clone().into_bytes(), || {
                wingfit_core::formats::read_2d(path).expect("reads")
            })
        })
    });
    g.finish();
}

criterion_group!(benches, bench_reconstruct, bench_fill, bench_wide_header);
criterion_main!(benches);
