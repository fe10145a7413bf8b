//! A small mutation fuzzer for the readers: seed inputs are mutated (bytes flipped, inserted,
//! deleted, duplicated, tokens of the formats spliced in, seeds crossed) and each mutant is read;
//! a reader must return, with a value or a named error, and never panic or hang. Deterministic
//! per seed; the number of cases comes from WINGFIT_FUZZ_CASES (the bench script runs a million).
//! A panicking input is written under target/fuzz-crashes/ for its regression file; the inputs
//! kept in tests/fuzz/crashes/READER/ are replayed first on every run.
#![allow(dead_code)]

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Tokens of the formats read: what a mutation splices in to reach deeper code.
const TOKENS: &[&[u8]] = &[
    b"NaN",
    b"nan",
    b"inf",
    b"-Inf",
    b"1e308",
    b"-1e308",
    b"9223372036854775807",
    b"0",
    b"-1",
    b"1e-320",
    b"0.5",
    b",",
    b",,",
    b"\n",
    b"\r\n",
    b"\"",
    b"_cam",
    b"_cam_",
    b"_cam1_X",
    b"_X",
    b"_Y",
    b"_Z",
    b"cam1_offset",
    b"pt1",
    b"+-CI",
    b"_dltres",
    b"=",
    b"[",
    b"]",
    b"[[",
    b"]]",
    b"{",
    b"}",
    b"#",
    b"\xef\xbb\xbf",
    b"\0",
    b"\xff",
    b"true",
    b"\"\"\"",
    b"'",
    b"v ",
    b"f ",
    b"vt ",
    b"vn ",
    b"1/2/3",
    b"//",
    b"o ",
    b"-0",
    b"1e6",
    b"4294967296",
    b"18446744073709551616",
];

pub struct Stats {
    pub reader: String,
    pub cases: u64,
    pub errors: u64,
    pub panics: u64,
    pub slowest: Duration,
    pub time: Duration,
}

fn cases_asked() -> Option<u64> {
    std::env::var("WINGFIT_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
}

/// Cases per in-memory reader: WINGFIT_FUZZ_CASES, or 20,000 in the suite.
pub fn cases() -> u64 {
    cases_asked().unwrap_or(20_000)
}

/// Cases per reader that writes a file per case: WINGFIT_FUZZ_CASES, or 5,000 in the suite
/// (they are slower per case).
pub fn cases_on_disk() -> u64 {
    cases_asked().unwrap_or(5_000)
}

pub fn mutate(rng: &mut ChaCha8Rng, seeds: &[Vec<u8>]) -> Vec<u8> {
    let mut b = seeds[rng.gen_range(0..seeds.len())].clone();
    for _ in 0..rng.gen_range(1..=3) {
        let n = b.len();
        match rng.gen_range(0..8) {
            0 if n > 0 => {
                let i = rng.gen_range(0..n);
                b[i] ^= 1 << rng.gen_range(0..8);
            }
            1 => {
                let i = rng.gen_range(0..=n);
                b.insert(i, rng.r#gen());
            }
            2 if n > 0 => {
                let i = rng.gen_range(0..n);
                let j = (i + rng.gen_range(1..=16)).min(n);
                b.drain(i..j);
            }
            3 if n > 0 => {
                let i = rng.gen_range(0..n);
                let j = (i + rng.gen_range(1..=64)).min(n);
                let part = b[i..j].to_vec();
                let at = rng.gen_range(0..=b.len());
                b.splice(at..at, part);
            }
            4 | 5 => {
                let t = TOKENS[rng.gen_range(0..TOKENS.len())];
                let i = rng.gen_range(0..=n);
                if rng.gen_bool(0.5) && i < n {
                    // Replace a number-like run, so that values change, not only the layout.
                    let j = (i..n)
                        .find(|&k| !b[k].is_ascii_digit() && b[k] != b'.')
                        .unwrap_or(n);
                    b.splice(i..j, t.iter().copied());
                } else {
                    b.splice(i..i, t.iter().copied());
                }
            }
            6 if n > 0 => b.truncate(rng.gen_range(0..n)),
            _ => {
                let other = &seeds[rng.gen_range(0..seeds.len())];
                let i = rng.gen_range(0..=n);
                let j = rng.gen_range(0..=other.len());
                b.truncate(i);
                b.extend_from_slice(&other[j..]);
            }
        }
    }
    b
}

fn crash_dir(reader: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("target/fuzz-crashes")
        .join(reader)
}

pub fn regression_dir(reader: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz/crashes")
        .join(reader)
}

/// Reads `cases` mutants of `seeds` with `read`, which returns Err(message) for a refused input;
/// `named` says whether a message names what it must (the file). Fails on a panic, a message
/// that names nothing, or one input read for longer than `HANG`.
pub fn run(
    reader: &str,
    n: u64,
    seeds: &[Vec<u8>],
    read: impl Fn(&[u8]) -> Result<(), String>,
    named: impl Fn(&str) -> bool,
) -> Stats {
    const HANG: Duration = Duration::from_secs(10);
    // Panics are caught and counted; their messages would flood the output.
    static QUIET: std::sync::Once = std::sync::Once::new();
    QUIET.call_once(|| std::panic::set_hook(Box::new(|_| {})));
    let started = Arc::new(AtomicU64::new(u64::MAX));
    let t0 = Instant::now();
    {
        let started = started.clone();
        let reader = reader.to_owned();
        std::thread::spawn(move || {
            loop {
                std::thread::sleep(Duration::from_millis(200));
                let s = started.load(Ordering::Relaxed);
                if s != u64::MAX && t0.elapsed().as_millis() as u64 - s > HANG.as_millis() as u64 {
                    eprintln!("fuzz {reader}: an input has been read for over {HANG:?}: a hang");
                    std::process::exit(2);
                }
            }
        });
    }
    let mut replay: Vec<Vec<u8>> = std::fs::read_dir(regression_dir(reader))
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().is_file())
        .filter_map(|e| std::fs::read(e.path()).ok())
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed ^ reader.len() as u64);
    let mut stats = Stats {
        reader: reader.to_owned(),
        cases: 0,
        errors: 0,
        panics: 0,
        slowest: Duration::ZERO,
        time: Duration::ZERO,
    };
    let mut failures = Vec::new();
    let total = replay.len() as u64 + seeds.len() as u64 + n;
    for k in 0..total {
        let input = if let Some(r) = replay.pop() {
            r
        } else if (k as usize) < seeds.len() {
            seeds[k as usize].clone()
        } else {
            mutate(&mut rng, seeds)
        };
        let t = Instant::now();
        started.store(t0.elapsed().as_millis() as u64, Ordering::Relaxed);
        let outcome = catch_unwind(AssertUnwindSafe(|| read(&input)));
        started.store(u64::MAX, Ordering::Relaxed);
        stats.slowest = stats.slowest.max(t.elapsed());
        stats.cases += 1;
        match outcome {
            Ok(Ok(())) => {}
            Ok(Err(m)) => {
                stats.errors += 1;
                if !named(&m) && failures.len() < 5 {
                    failures.push(format!("an unnamed error: {m}"));
                }
            }
            Err(_) => {
                stats.panics += 1;
                let dir = crash_dir(reader);
                let _ = std::fs::create_dir_all(&dir);
                let p = dir.join(format!("crash-{k}"));
                let _ = std::fs::write(&p, &input);
                if failures.len() < 5 {
                    failures.push(format!("a panic, input kept at {}", p.display()));
                }
            }
        }
    }
    stats.time = t0.elapsed();
    eprintln!(
        "fuzz {:<14} {:>9} cases  {:>9} refused  {} panics  0 hangs  slowest {:.1} ms  {:.1} s",
        stats.reader,
        stats.cases,
        stats.errors,
        stats.panics,
        stats.slowest.as_secs_f64() * 1e3,
        stats.time.as_secs_f64()
    );
    assert!(
        failures.is_empty(),
        "fuzz {reader}: {}",
        failures.join("\n")
    );
    stats
}
