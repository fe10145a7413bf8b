//! Speed targets of the fit (issue 3), on the 2-core reference machine: fit 5,000 frames in under
//! 50 ms with `analytic` and under 1 s with `lsq`. Run with `cargo bench -p wingfit-core --bench fit`.

use std::collections::BTreeMap;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use wingfit_core::V3;
use wingfit_core::capture::Provenance;
use wingfit_core::progress::Silent;
use wingfit_core::session::Solver;
use wingfit_core::synth::Filming;
use wingfit_core::synth::bird::{BirdOptions, fly};
use wingfit_core::wing::Markers;
use wingfit_core::wing::{FitOptions, fit};
use wingfit_core::wing::{Rig, Side};

fn markers(rig: &Rig, n_frames: usize) -> Markers {
    // 5,000 frames carry the bird 44 m, far out of the cameras' view, so the bench perturbs the
    // true 3D markers by 0.5 mm instead of going through the cameras.
    let bird = fly(
        rig,
        &BirdOptions {
            n_frames,
            filming: Filming {
                occlusion: 0.0,
                ..Filming::default()
            },
            ..Default::default()
        },
    );
    let mut t = bird.truth.markers.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let nd = Normal::new(0.0, 0.0005).expect("valid sd");
    for s in t.series_mut().flatten() {
        for v in &mut s.xyz {
            *v += nd.sample(&mut rng);
        }
        s.provenance = Provenance::Measured;
    }
    let map: BTreeMap<String, String> = t
        .point_names
        .iter()
        .map(|n| (n.clone(), n.clone()))
        .collect();
    Markers::from_tracks(&t, &map).expect("markers")
}

fn bench_fit(c: &mut Criterion) {
    let rig =
        Rig::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../rigs/red_winged_blackbird.toml"))
            .expect("rig");
    let m = markers(&rig, 5000);
    let up = V3::new(0.0, 0.0, 1.0);
    let mut g = c.benchmark_group("fit");
    g.sample_size(10);
    for solver in [Solver::Analytic, Solver::Lsq] {
        g.bench_function(format!("fit 5,000 frames ({solver:?})"), |b| {
            b.iter(|| {
                fit(
                    &rig,
                    &m,
                    up,
                    500.0,
                    &FitOptions::new(solver, Side::Right),
                    &Silent,
                )
                .expect("fits")
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_fit);
criterion_main!(benches);
