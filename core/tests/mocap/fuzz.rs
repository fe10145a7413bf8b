//! Fuzz-ish robustness: each reader is fed 5,000 random mutations of valid files and must not
//! panic. Where a mutation still reads, writing it and reading it back must give the same values
//! (bit for bit), and every error must point at a line the text has (or the one after it).

use wingfit_core::formats::mocap::{Error, dlc, named, trc};

/// How many mutated texts each reader is fed.
const CASES: usize = 5_000;

/// SplitMix64: a tiny deterministic generator, so that a failure replays (no `rand` dependency).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A number in `0..n` (`n` > 0).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Pieces that the formats give meaning to, or that break numbers and layouts.
const TOKENS: &[&str] = &[
    "\t",
    ",",
    "\n",
    "\r\n",
    "\r",
    "\"",
    " ",
    "",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "-",
    ".",
    "e",
    "E",
    "1e309",
    "-0",
    "0",
    "9",
    "1.5",
    "99999999999999999999",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "é",
    "💥",
    "\u{feff}",
    "{name}",
    "{axis}",
    "x",
    "y",
    "z",
    "X1",
    "likelihood",
    "individuals",
    "scorer",
    "bodyparts",
    "coords",
    "Frame#",
    "Time",
    "PathFileType",
    "NumFrames",
    "mm",
    "img0012.png",
    "/",
    "\\",
];

/// One to four random edits of `text`: characters or tokens inserted, replaced or deleted, lines
/// deleted, duplicated or swapped, the text cut short.
fn mutate(rng: &mut Rng, text: &str) -> String {
    let mut c: Vec<char> = text.chars().collect();
    for _ in 0..1 + rng.below(4) {
        let at = rng.below(c.len() + 1);
        let tok = TOKENS[rng.below(TOKENS.len())];
        let token = || tok.chars();
        // The line around `at`, as a range of `c`.
        let line = |c: &[char], at: usize| {
            let start = c[..at]
                .iter()
                .rposition(|&x| x == '\n')
                .map_or(0, |p| p + 1);
            let end = c[at..]
                .iter()
                .position(|&x| x == '\n')
                .map_or(c.len(), |p| at + p + 1);
            start..end
        };
        match rng.below(8) {
            0 => drop(c.drain(at..(at + 1 + rng.below(8)).min(c.len()))),
            1 => drop(c.splice(at..at, token())),
            2 => drop(c.splice(at..(at + 1).min(c.len()), token())),
            3 => drop(c.drain(line(&c, at))),
            4 => {
                let l: Vec<char> = c[line(&c, at)].to_vec();
                c.splice(at..at, l);
            }
            5 => {
                let (a, b) = (line(&c, at), line(&c, rng.below(c.len() + 1)));
                if a.end <= b.start {
                    let (la, lb) = (c[a.clone()].to_vec(), c[b.clone()].to_vec());
                    c.splice(b, la);
                    c.splice(a, lb);
                }
            }
            6 => c.truncate(at),
            _ => {
                if let Some(d) = c.get_mut(at) {
                    *d = char::from(b'0' + rng.below(10) as u8);
                }
            }
        }
    }
    c.into_iter().collect()
}

/// Errors point at a line of the text, or the one just after it (a file that ends too soon).
fn check_error(e: &Error, text: &str) {
    let _ = e.to_string();
    if let Some(l) = e.line() {
        let lines = text.split('\n').count();
        assert!(
            (1..=lines + 1).contains(&l),
            "line {l} of a {lines}-line text: {e}\n{text:?}"
        );
    }
}

/// Runs `read(k, text)` on `CASES` mutations, case `k` of seed `k % seeds.len()`; on success
/// `round_trip` must hold.
fn fuzz<T>(
    seed: u64,
    seeds: &[String],
    read: impl Fn(usize, &str) -> Result<T, Error>,
    round_trip: impl Fn(&T),
) {
    let mut rng = Rng(seed);
    let mut ok = 0;
    for k in 0..CASES {
        let text = mutate(&mut rng, &seeds[k % seeds.len()]);
        match read(k, &text) {
            Ok(v) => {
                ok += 1;
                round_trip(&v);
            }
            Err(e) => check_error(&e, &text),
        }
    }
    println!("{ok} of {CASES} mutations still read");
}

/// A synthetic TRC capture with gaps, in both the writer's and a hand-made layout.
fn trc_seeds() -> Vec<String> {
    let frames = (0..6)
        .map(|f| {
            (0..3)
                .map(|m| ((f + m) % 4 != 0).then(|| [f as f64 * 0.1, -1.5e-3, 1e6]))
                .collect()
        })
        .collect();
    let names = vec!["wrist".into(), "elbow".into(), "tip".into()];
    let times = (0..6).map(|f| f as f64 / 500.0).collect();
    let t = trc::Trc {
        rate_hz: 500.0,
        camera_rate_hz: 500.0,
        units: "mm".into(),
        names,
        first_frame: 1,
        frames,
        times,
    };
    let tiny = "PathFileType\t4\t(X/Y/Z)\tt.trc\r\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\r\n60\t60\t2\t2\tm\t60\t1\t2\r\nFrame#\tTime\ta\t\t\tb\t\t\r\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\r\n1\t-0.01\t1\t2\t3\tNaN\tNaN\tNaN\t\r\n2\t0\t4\t5\t6\t7\t8\t9\t\r\n";
    let mut seeds = vec![trc::write(&t), tiny.to_owned()];
    let real = std::fs::read_to_string(
        super::trc_dir()
            .unwrap_or_default()
            .join("leg39_swing_short.trc"),
    );
    seeds.extend(real.ok());
    seeds
}

#[test]
fn trc_survives_mutations() {
    fuzz(
        1,
        &trc_seeds(),
        |_, text| trc::read(text),
        |t| {
            let back = trc::read(&trc::write(t)).expect("what was read is written readably");
            assert_eq!(format!("{back:?}"), format!("{t:?}"));
        },
    );
}

#[test]
fn dlc_survives_mutations() {
    let single = "scorer,net,net,net,net,net,net\nbodyparts,wrist,wrist,wrist,tip,tip,tip\ncoords,x,y,likelihood,x,y,likelihood\n0,10.5,20.25,0.99,,,\n1,11,21,0.3,5,6,1\n2,1e-3,2,0,3,4,0.5\n";
    let multi = "scorer,s,s,s,s,s,s\nindividuals,bird1,bird1,bird1,bird2,bird2,bird2\nbodyparts,wrist,wrist,wrist,wrist,wrist,wrist\ncoords,x,y,likelihood,x,y,likelihood\nlabeled-data/v/img0012.png,1,2,0.5,3,4,0.25\nlabeled-data/v/img0013.png,,,,3,4,0.25\n";
    let split = "scorer,,,s,s,s\nbodyparts,,,tip,tip,tip\ncoords,,,x,y,likelihood\nlabeled-data,v,img7.jpg,1,2,0.5\nlabeled-data,v,img8.jpg,\"1.5\",2,1\n";
    let seeds = [single, multi, split].map(str::to_owned);
    fuzz(
        2,
        &seeds,
        |_, text| dlc::read(text),
        |d| {
            let back = dlc::read(&dlc::write(d)).expect("what was read is written readably");
            assert_eq!(format!("{back:?}"), format!("{d:?}"));
        },
    );
}

#[test]
fn named_survives_mutations() {
    let rot = "frame,time,wrist_rot_xyz_1,wrist_rot_xyz_2,wrist_rot_xyz_3,elbow_rot_xyz_X,elbow_rot_xyz_Y,elbow_rot_xyz_Z\n0,0,1,2,3,4,5,6\n1,0.002,7,,9,NaN,nan,NaN\n2,0.004,-0,1e300,5e-324,1,2,3\n";
    let first = "t,x_a_b,y_a_b,z_a_b,1.c,2.c,3.c\n0,1,2,3,,,\n1,4,5,6,-1,-2,-3\n";
    // Each seed with its own pattern; every seventh case a pattern that may not fit, or is bad.
    let own = ["{name}_rot_xyz_{axis}", "{axis}_{name}"];
    let other = [
        "{name}{axis}",
        "{axis}{name}",
        "{name}",
        "{axis}_{axis}{name}",
        "a{name}b{axis}c",
    ];
    let pattern = |k: usize| {
        if k.is_multiple_of(7) {
            other[k / 7 % other.len()]
        } else {
            own[k % 2]
        }
    };
    let seeds = [rot, first].map(str::to_owned);
    let read = |k, text: &str| named::read(text, pattern(k)).map(|n| (n, pattern(k)));
    fuzz(4, &seeds, read, |(n, p)| {
        let text = named::write(n, p).unwrap();
        let back = named::read(&text, p).expect("what was read is written readably");
        assert_eq!(format!("{back:?}"), format!("{n:?}"));
    });
}
