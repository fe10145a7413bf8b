//! wingfit as a library: fit a session and print what a biomechanist looks at first, writing
//! nothing. `cargo run --release -p wingfit-core --example fit_session [SESSION.toml]`.

use std::path::Path;

use wingfit_core::pipeline::RunOptions;
use wingfit_core::progress::Silent;
use wingfit_core::session::Session;

/// The lines this example prints for a session.
pub fn summary(session: &Path) -> wingfit_core::Result<Vec<String>> {
    let run = Session::load(session)?.run(&RunOptions::default(), &Silent)?;
    let report = run.report();
    let mut lines = vec![format!(
        "{}: {} of {} frames fitted ({:?} solver)",
        session.display(),
        report.fitted_frames,
        report.frames,
        report.solver
    )];
    for b in &report.bones.bones {
        lines.push(format!(
            "  {:<8} {:.1} mm",
            b.bone.as_str(),
            b.length_m * 1e3
        ));
    }
    if let Some(f) = report.wingbeats.frequency_hz {
        lines.push(format!("  wingbeat {f:.2} Hz"));
    }
    Ok(lines)
}

#[allow(dead_code)]
fn main() {
    let default = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/sample/session.toml"
    );
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| default.to_owned());
    match summary(Path::new(&path)) {
        Ok(lines) => lines.iter().for_each(|l| println!("{l}")),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
