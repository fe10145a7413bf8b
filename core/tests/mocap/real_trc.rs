//! Every TRC file under the shared data directory (../shared/data/trc, or $WINGFIT_DATA/trc)
//! must read, give the values its text holds bit for bit, and round-trip through `write`.

use std::path::PathBuf;

use wingfit_core::formats::mocap::trc;

/// What `SOURCES.md` says of each file: markers, frames, units, rate.
const EXPECTED: &[(&str, usize, usize, &str, f64)] = &[
    ("walk1.trc", 28, 364, "mm", 150.0),
    ("Balancing_for_IK.trc", 21, 100, "m", 60.0),
    ("arm26_elbow_flex.trc", 3, 121, "mm", 120.0),
    ("leg39_swing_short.trc", 41, 14, "mm", 60.0),
];

/// The data rows of a TRC text by a naive split, independent of the reader: frame, time and the
/// coordinates (`None` for an empty cell) of each row.
fn naive_rows(text: &str) -> Vec<(i64, f64, Vec<Option<f64>>)> {
    let rows = text.lines().skip(5).filter(|l| !l.trim().is_empty());
    rows.map(|l| {
        let cells: Vec<&str> = l.split('\t').map(str::trim).collect();
        let coords = cells[2..]
            .iter()
            .map(|c| c.parse().ok().filter(|v: &f64| !v.is_nan()));
        (
            cells[0].parse().unwrap(),
            cells[1].parse().unwrap(),
            coords.collect(),
        )
    })
    .collect()
}

#[test]
fn every_real_trc_file_reads_exactly_and_round_trips() {
    let Some(dir) = super::trc_dir() else {
        return;
    };
    let entries = std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let mut files: Vec<PathBuf> = entries.map(|e| e.unwrap().path()).collect();
    files.retain(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("trc")));
    files.sort();
    assert!(!files.is_empty(), "no .trc file in {}", dir.display());
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(path).unwrap();
        let t = trc::read(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        let missing = t.frames.iter().flatten().filter(|s| s.is_none()).count();
        println!(
            "{name}: {} markers, {} frames, {} Hz, {}, first frame {}, {missing} missing samples",
            t.names.len(),
            t.frames.len(),
            t.rate_hz,
            t.units,
            t.first_frame
        );
        if let Some(&(_, markers, frames, units, rate)) = EXPECTED.iter().find(|e| e.0 == name) {
            let got = (t.names.len(), t.frames.len(), t.units.as_str(), t.rate_hz);
            assert_eq!(got, (markers, frames, units, rate), "{name}");
        }
        // Each value is the f64 its cell spells, bit for bit.
        let rows = naive_rows(&text);
        assert_eq!(rows.len(), t.frames.len(), "{name}");
        for (k, (frame, time, coords)) in rows.iter().enumerate() {
            assert_eq!(
                (*frame, time.to_bits()),
                (t.first_frame + k as i64, t.times[k].to_bits())
            );
            for (m, sample) in t.frames[k].iter().enumerate() {
                let cell = |a: usize| coords.get(3 * m + a).copied().flatten();
                let naive = [cell(0), cell(1), cell(2)];
                let naive = naive
                    .iter()
                    .all(Option::is_some)
                    .then(|| naive.map(Option::unwrap));
                assert_eq!(
                    format!("{sample:?}"),
                    format!("{naive:?}"),
                    "{name} row {k}"
                );
            }
        }
        // Debug text of f64s is their shortest round-trip form: equal text, equal bits.
        let back = trc::read(&trc::write(&t)).unwrap_or_else(|e| panic!("{name} rewritten: {e}"));
        assert_eq!(format!("{back:?}"), format!("{t:?}"), "{name}");
    }
    // Facts of the files beyond the counts (SOURCES.md): leg39's first time is negative.
    let leg = trc::read(&std::fs::read_to_string(dir.join("leg39_swing_short.trc")).unwrap());
    assert!(leg.unwrap().times[0] < 0.0);
}
