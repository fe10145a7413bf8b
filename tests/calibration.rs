//! A session's `[calibration]` through the binary: `wingfit synth` writes the table the bundled
//! sample has, and a table that is wrong on its own stops `wingfit run` with the session's file,
//! line and key before anything is written. (What needs the DLT file, the number of cameras and the
//! files themselves, is checked when the calibration is run: core's `session::calibration` tests.)

mod common;

use std::path::Path;

fn sample() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/sample"))
}

/// The `[calibration]` table of a session's text, header to the next table.
fn calibration_table(text: &str) -> String {
    let start = text
        .find("[calibration]\n")
        .unwrap_or_else(|| panic!("no [calibration] in:\n{text}"));
    let rest = &text[start..];
    let end = rest[1..].find("\n[").map_or(rest.len(), |i| i + 2);
    rest[..end].trim_end().to_owned()
}

#[test]
fn synth_writes_the_calibration_table_of_the_sample() {
    let dir = tempfile::tempdir().unwrap();
    common::synth(dir.path(), &["--seed", "1", "--no-footage"]);
    let written = std::fs::read_to_string(dir.path().join("session.toml")).unwrap();
    let bundled = std::fs::read_to_string(sample().join("session.toml")).unwrap();
    assert_eq!(calibration_table(&written), calibration_table(&bundled));
    // And it names files synth wrote: the session loads, which checks that they are there.
    let s = wingfit_core::session::Session::load(&dir.path().join("session.toml")).unwrap();
    let c = s.calibration.expect("a [calibration]");
    assert_eq!(c.object, dir.path().join("calib_object.csv"));
    assert_eq!(c.images.len(), 2);
    // A DeepLabCut capture names the same files, and its load checks them against its two CSVs.
    let dlc = tempfile::tempdir().unwrap();
    common::synth(dlc.path(), &["--seed", "1", "--no-footage", "--dlc"]);
    let text = std::fs::read_to_string(dlc.path().join("session.toml")).unwrap();
    assert_eq!(calibration_table(&text), calibration_table(&bundled));
    let s = wingfit_core::session::Session::load(&dlc.path().join("session.toml")).unwrap();
    assert_eq!(
        s.calibration.expect("a [calibration]").images,
        (1..=2)
            .map(|k| dlc.path().join(format!("calib_cam{k}.csv")))
            .collect::<Vec<_>>()
    );
}

/// `wingfit run` on the sample's session with `from` replaced by `to`, written beside the sample's
/// files in a temporary folder: it must fail with each of `expect` in its message, leaving no fit.
fn run_fails(from: &str, to: &str, expect: &[&str]) {
    let text = std::fs::read_to_string(sample().join("session.toml")).unwrap();
    assert!(text.contains(from), "{from}");
    let sample_dir = sample().display().to_string().replace('\\', "/");
    // Every path of the sample, made to point back at it from the temporary folder.
    let text = text
        .replace(from, to)
        .replace("\"../../rigs/", &format!("\"{sample_dir}/../../rigs/"))
        .replace("= \"cal", &format!("= \"{sample_dir}/cal"))
        .replace("= \"trial", &format!("= \"{sample_dir}/trial"))
        .replace("= \"truth", &format!("= \"{sample_dir}/truth"))
        .replace("[\"calib", &format!("[\"{sample_dir}/calib"))
        .replace(", \"calib", &format!(", \"{sample_dir}/calib"))
        .replace("footage = \"", &format!("footage = \"{sample_dir}/"));
    common::run_fails_on(&text, expect);
}

#[test]
fn a_bad_calibration_table_stops_the_run_with_its_line() {
    let text = std::fs::read_to_string(sample().join("session.toml")).unwrap();
    let line = |start: &str| text.lines().position(|l| l.starts_with(start)).unwrap() + 1;
    run_fails(
        "[\"calib_cam1.csv\", \"calib_cam2.csv\"]",
        "[\"calib_cam1.csv\"]",
        &[
            "bad_session.toml",
            &format!("line {}", line("images = ")),
            "calibration.images",
            "1 image file(s)",
        ],
    );
    run_fails(
        "xypts = \"trial_xypts.csv\"",
        "xyzpts = \"truth_xyzpts.csv\"",
        &[
            "bad_session.toml",
            &format!("line {}", line("[calibration]")),
            "field `calibration`",
            "needs a 2D capture",
        ],
    );
    run_fails(
        "object = \"calib_object.csv\"",
        "object = \"calib_object.csv\"\nleave_one_out = false",
        &[
            "bad_session.toml",
            &format!("line {}", line("object = ") + 1),
            "unknown field `leave_one_out`",
        ],
    );
}
