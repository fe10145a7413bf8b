//! Outputs are whole or absent: `run`, `reconstruct` and `overlay` killed (SIGKILL) at random
//! points while replacing an earlier output leave, each time, the earlier output or the new one,
//! whole as its manifest proves (`wingfit check`); two writers into one output meet a clear
//! refusal; SIGINT and SIGTERM leave the earlier output and no temporary files.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use common::{BLACKBIRD, bin, run, stderr};
use rand::{Rng, SeedableRng};

/// Two takes of different birds (seeds, sides) long enough that a run takes a while.
fn takes(dir: &Path, frames: &str) -> (PathBuf, PathBuf) {
    let mut out = Vec::new();
    for (name, seed, side) in [("capA", "1", "rig"), ("capB", "2", "mirrored")] {
        let cap = dir.join(name);
        let o = run(&[
            "synth",
            "--rig",
            BLACKBIRD,
            "--out",
            cap.to_str().unwrap(),
            "--frames",
            frames,
            "--seed",
            seed,
            "--side",
            side,
            "--no-footage",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        out.push(cap);
    }
    (out[0].clone(), out[1].clone())
}

fn spawn(args: &[String]) -> Child {
    bin()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the wingfit binary starts")
}

/// Runs the command to its end, returning how long it took.
fn timed(args: &[String]) -> Duration {
    let t = Instant::now();
    let o = bin().args(args).output().expect("wingfit runs");
    assert!(o.status.success(), "{:?}: {}", args, stderr(&o));
    t.elapsed()
}

/// `wingfit check OUT`, which must find a whole output: its manifest.
fn whole(out: &str) -> String {
    let o = run(&["check", out, "--json"]);
    assert!(
        o.status.success(),
        "{out} is not whole after a kill: {}",
        stderr(&o)
    );
    String::from_utf8(o.stdout).unwrap()
}

/// Names under `dir` that a writer left: temporaries, journals and claims.
fn leftovers(dir: &Path) -> Vec<String> {
    let mut v = Vec::new();
    for e in walk(dir) {
        let name = e.file_name().unwrap().to_string_lossy().into_owned();
        if name.contains(".wingfit-") {
            v.push(e.display().to_string());
        }
    }
    v
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        out.push(p.clone());
        if p.is_dir() {
            out.extend(walk(&p));
        }
    }
    out
}

/// Kills `new` (SIGKILL) at 20 random points while it replaces the output of `old`; after each,
/// `wingfit check` must find the one or the other whole.
fn killed_at_random_points(old: &[String], new: &[String], out: &str, dir: &Path) {
    // The new output's manifest, then the old one's: both into `out`, as the kills will see them.
    let full = timed(new);
    let new_manifest = whole(out);
    timed(old);
    let old_manifest = whole(out);
    assert_ne!(old_manifest, new_manifest);
    let seed = 11;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (mut kept, mut replaced) = (0, 0);
    for i in 0..20 {
        // Half the kills anywhere in the run, half near its end, where it commits (the run is
        // slower here than alone when other tests share the machine, hence the wide range).
        let frac = if i % 2 == 0 {
            rng.gen_range(0.0..1.5)
        } else {
            rng.gen_range(0.7..1.5)
        };
        let mut child = spawn(new);
        std::thread::sleep(full.mul_f64(frac));
        let _ = child.kill();
        let _ = child.wait();
        let m = whole(out);
        if m == old_manifest {
            kept += 1;
        } else if m == new_manifest {
            replaced += 1;
            timed(old);
        } else {
            panic!("kill {i} (seed {seed}) left an output that is neither: {m}");
        }
        // `check` took the output's claim, which sweeps what the killed writer left.
        assert_eq!(leftovers(dir), Vec::<String>::new(), "after kill {i}");
    }
    eprintln!(
        "{out}: 20 kills over a {:.0} ms command: earlier output whole {kept} times, new whole {replaced}",
        full.as_secs_f64() * 1e3
    );
}

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

#[test]
fn run_killed_anywhere_leaves_one_whole_fit() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = takes(dir.path(), "1200");
    let out = dir.path().join("fit");
    let out = out.to_str().unwrap();
    let session = |cap: &Path| cap.join("session.toml").display().to_string();
    let old = s(&["run", &session(&a), "--out", out]);
    let new = s(&["run", &session(&b), "--out", out]);
    killed_at_random_points(&old, &new, out, dir.path());
}

#[test]
fn reconstruct_killed_anywhere_leaves_one_whole_set_of_files() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = takes(dir.path(), "1500");
    let prefix = dir.path().join("r07_").display().to_string();
    let recon = |cap: &Path, ci: bool| {
        let mut v = s(&[
            "reconstruct",
            "--dlt",
            &cap.join("cal_dltCoefs.csv").display().to_string(),
            "--xypts",
            &cap.join("trial_xypts.csv").display().to_string(),
            "--out",
            &prefix,
            "--fill-gaps",
            "20",
        ]);
        if ci {
            v.extend(s(&["--ci", "--ci-draws", "300"]));
        }
        v
    };
    // The earlier run wrote intervals, the later does not: its xyzCI.csv must not survive.
    killed_at_random_points(&recon(&a, true), &recon(&b, false), &prefix, dir.path());
    timed(&recon(&b, false));
    assert!(!Path::new(&format!("{prefix}xyzCI.csv")).exists());
}

#[test]
fn overlay_killed_anywhere_leaves_one_whole_folder() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = takes(dir.path(), "300");
    let mut fits = Vec::new();
    for cap in [&a, &b] {
        let fit = cap.join("fit");
        let o = run(&[
            "run",
            cap.join("session.toml").to_str().unwrap(),
            "--out",
            fit.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        fits.push(fit);
    }
    let out = dir.path().join("ov").display().to_string();
    let overlay = |cap: &Path, fit: &Path, frames: &str| {
        s(&[
            "overlay",
            &cap.join("session.toml").display().to_string(),
            "--fit",
            &fit.display().to_string(),
            "--camera",
            "side",
            "--no-footage",
            "--frames",
            frames,
            "--out",
            &out,
        ])
    };
    killed_at_random_points(
        &overlay(&a, &fits[0], "0..299"),
        &overlay(&b, &fits[1], "0..99"),
        &out,
        dir.path(),
    );
}

#[test]
fn two_runs_into_one_folder_one_is_refused_and_the_fit_is_whole() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = takes(dir.path(), "1200");
    let out = dir.path().join("fit").display().to_string();
    let runs: Vec<Child> = [&a, &b]
        .iter()
        .map(|cap| {
            spawn(&s(&[
                "run",
                &cap.join("session.toml").display().to_string(),
                "--out",
                &out,
            ]))
        })
        .collect();
    let outcomes: Vec<_> = runs
        .into_iter()
        .map(|c| c.wait_with_output().unwrap())
        .collect();
    let ok = outcomes.iter().filter(|o| o.status.success()).count();
    assert_eq!(ok, 1, "exactly one of two concurrent runs succeeds");
    let refused = outcomes.iter().find(|o| !o.status.success()).unwrap();
    let err = stderr(refused);
    assert!(
        err.contains("another wingfit (process ") && err.contains("is writing it"),
        "{err}"
    );
    whole(&out);
    assert_eq!(leftovers(dir.path()), Vec::<String>::new());
}

#[test]
fn sigint_and_sigterm_keep_the_earlier_output_and_remove_temporaries() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = takes(dir.path(), "2000");
    let out = dir.path().join("fit").display().to_string();
    let session = |cap: &Path| cap.join("session.toml").display().to_string();
    timed(&s(&["run", &session(&a), "--out", &out]));
    let before = whole(&out);
    for (sig, code) in [("INT", 130), ("TERM", 143)] {
        // Killed once its capture is reconstructed, so that it is fitting or writing: its own
        // progress says when, where a sleep timed from another run missed it once the solve got
        // faster and the tests ran beside each other.
        let mut child = bin()
            .args(s(&[
                "run",
                &session(&b),
                "--out",
                &out,
                "--progress",
                "json",
            ]))
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("the wingfit binary starts");
        let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
        let reconstructed = lines.by_ref().map_while(|l| l.ok()).any(|l| {
            l.contains("leave-one-out")
                || (l.contains("\"reconstructing\"") && {
                    let v: serde_json::Value = serde_json::from_str(&l).unwrap();
                    v["done"] == v["total"]
                })
        });
        assert!(
            reconstructed,
            "SIG{sig}: the run ended before it reconstructed"
        );
        let k = std::process::Command::new("kill")
            .args([format!("-{sig}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(k.success());
        let rest: Vec<String> = lines.map_while(|l| l.ok()).collect();
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(code), "SIG{sig}: {rest:?}");
        assert!(
            rest.iter()
                .any(|l| l.contains(&format!("interrupted by SIG{sig}"))),
            "{rest:?}"
        );
        // Nothing left, not even for a later writer to sweep.
        assert_eq!(leftovers(dir.path()), Vec::<String>::new(), "SIG{sig}");
        assert_eq!(whole(&out), before);
    }
}
