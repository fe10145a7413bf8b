//! Speed target of the whole-fit bootstrap, on the 2-core reference machine: 200 draws on the
//! bundled sample (`examples/sample/session.toml`, 100 frames, two cameras) in under 10 s. Run
//! with `cargo bench -p wingfit-core --bench bootstrap`.

use criterion::{Criterion, criterion_group, criterion_main};
use wingfit_core::pipeline::RunOptions;
use wingfit_core::progress::Silent;
use wingfit_core::session::Session;

fn bench_bootstrap(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/sample/session.toml"
    );
    let run = Session::load(path.as_ref())
        .expect("the sample session")
        .run(&RunOptions::default(), &Silent)
        .expect("the sample's fit");
    let mut g = c.benchmark_group("bootstrap");
    g.sample_size(10);
    g.bench_function("200 draws on the sample", |b| {
        b.iter(|| run.bootstrap(200, 1, &Silent).expect("bootstrap"))
    });
    g.finish();
}

criterion_group!(benches, bench_bootstrap);
criterion_main!(benches);
