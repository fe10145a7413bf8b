//! Helpers shared by the end-to-end tests of the binary.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wingfit"))
}

pub fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the wingfit binary runs")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[path = "data.rs"]
mod data_dir;
#[allow(unused_imports)]
pub use data_dir::data;

/// A numeric CSV with a header: (header, rows), NaN for `NaN`.
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header = r.headers().unwrap().iter().map(str::to_owned).collect();
    let rows = r
        .records()
        .map(|rec| {
            rec.unwrap()
                .iter()
                .map(|c| c.parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (header, rows)
}

/// Every file under `dir`, as paths relative to it, sorted.
pub fn files_in(dir: &Path) -> Vec<String> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<String>) {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else if let Ok(r) = p.strip_prefix(root) {
                out.push(r.to_string_lossy().into_owned());
            }
        }
    }
    let mut v = Vec::new();
    walk(dir, dir, &mut v);
    v.sort();
    v
}

/// The red-winged blackbird rig of `rigs/`.
pub const BLACKBIRD: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/rigs/red_winged_blackbird.toml"
);

/// `wingfit synth --rig BLACKBIRD --out OUT EXTRA...`, which must succeed.
pub fn synth(out: &Path, extra: &[&str]) {
    let out = out.to_str().expect("a UTF-8 path");
    let mut args = vec!["synth", "--rig", BLACKBIRD, "--out", out];
    args.extend(extra);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Rewrites a fit directory's manifest for its files as they are now: a test that edits a fit
/// on purpose, to reach the reader behind the manifest check.
pub fn reseal(dir: &Path) {
    use wingfit_core::formats::manifest::{Entry, FIT_MANIFEST, Manifest};
    let path = dir.join(FIT_MANIFEST);
    let mut m = Manifest::read(&path).expect("a manifest");
    m.files = m
        .files
        .iter()
        .filter_map(|f| {
            let bytes = std::fs::read(dir.join(&f.name)).ok()?;
            Some(Entry::of(f.name.clone(), &bytes))
        })
        .collect();
    std::fs::write(path, m.to_json()).expect("manifest written");
}

/// `wingfit ARGS` fails with exit code 1, no panic, a message holding every one of `expect`,
/// and nothing at `out`.
pub fn refused(args: &[&str], out: &Path, expect: &[&str]) {
    let o = run(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for e in expect {
        assert!(err.contains(e), "`{e}` not in: {err}");
    }
    assert!(!out.exists(), "{} was left behind", out.display());
}

/// `wingfit run` on the session `text` (written to a temporary folder) is `refused`.
pub fn run_fails_on(text: &str, expect: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let sp = dir.path().join("bad_session.toml");
    std::fs::write(&sp, text).unwrap();
    let out = dir.path().join("fit");
    refused(
        &["run", sp.to_str().unwrap(), "--out", out.to_str().unwrap()],
        &out,
        expect,
    );
}
