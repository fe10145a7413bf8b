//! TRC marker files (OpenSim, Pose2Sim): this file owns reading and writing them.
//!
//! Layout, tab separated: line 1 `PathFileType 4 (X/Y/Z) <file name>`; line 2 the keys `DataRate
//! CameraRate NumFrames NumMarkers Units OrigDataRate OrigDataStartFrame OrigNumFrames`; line 3
//! their values; line 4 `Frame# Time` then each marker name followed by two empty cells; line 5
//! `X1 Y1 Z1 X2 ...`; then (usually after a blank line) one row `frame time x y z ...` per frame.
//! A missing sample is empty cells or NaN. OpenSim's convention is Y up; times are kept as
//! written (real files do not always follow `(frame - OrigDataStartFrame) / DataRate`).

use std::collections::HashMap;
use std::str::FromStr;

use super::{Error, all3, col, num, quote, value, values3, write3};

/// The units a TRC file may declare (compared case-insensitively).
const UNITS: [&str; 3] = ["mm", "cm", "m"];

/// Line 2 as OpenSim writes it (and [`write`] does).
const KEYS: &str = "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames";

/// The file name [`write`] puts on line 1: [`Trc`] does not keep one, and no reader uses it.
const FILE_NAME: &str = "markers.trc";

/// A TRC file's content.
#[derive(Debug, Clone, PartialEq)]
pub struct Trc {
    /// `DataRate`, in frames per second.
    pub rate_hz: f64,
    /// `CameraRate`, in frames per second.
    pub camera_rate_hz: f64,
    /// `Units`, lower case: `mm`, `cm` or `m`.
    pub units: String,
    /// The marker names, in column order.
    pub names: Vec<String>,
    /// The `Frame#` of the first row; row k is frame `first_frame + k`.
    pub first_frame: i64,
    /// The samples, `[frame][marker]`; `None` where a marker is missing.
    pub frames: Vec<Vec<Option<[f64; 3]>>>,
    /// The `Time` of each row, in seconds.
    pub times: Vec<f64>,
}

/// Lines 2 and 3, split at any whitespace: files pad values with spaces (`       364`) and
/// lines with trailing tabs. Values are found by their key's name, not position.
struct Header<'t> {
    keys: Vec<&'t str>,
    vals: Vec<&'t str>,
}

impl<'t> Header<'t> {
    /// The value of `key` (matched case-insensitively).
    fn get(&self, key: &str) -> Result<&'t str, Error> {
        let Some(k) = self.keys.iter().position(|k| k.eq_ignore_ascii_case(key)) else {
            let keys = "DataRate, CameraRate, NumFrames, NumMarkers, Units, ...";
            fail!(2, None, "no `{key}` key (line 2 names the keys: {keys})");
        };
        match self.vals.get(k) {
            Some(v) => Ok(v),
            None => fail!(3, Some(key), "fewer values than line 2 has keys"),
        }
    }

    /// The value of `key` as a `T` that `ok` accepts; else an error saying it is not `what`.
    fn parse<T: FromStr>(&self, key: &str, what: &str, ok: fn(&T) -> bool) -> Result<T, Error> {
        let v = self.get(key)?;
        match v.parse().ok().filter(ok) {
            Some(t) => Ok(t),
            None => fail!(3, Some(key), "{} is not {what}", quote(v)),
        }
    }
}

/// Reads a TRC file. Each row has Frame#, Time and three cells per marker (empty cells past
/// them, trailing tabs, are allowed); frame numbers must be consecutive (a `Trc` keeps only the
/// first). Errors name the line and field: a `NumMarkers` or `NumFrames` that disagrees with
/// the file, a row with the wrong number of fields, a cell that is not a number, units not mm,
/// cm or m.
pub fn read(text: &str) -> Result<Trc, Error> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let lines: Vec<&str> = text
        .split('\n')
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .collect();
    if lines[0].split_whitespace().next() != Some("PathFileType") {
        fail!(1, None, "a TRC file begins `PathFileType`");
    }
    if lines.len() < 5 {
        let n = lines.len() + 1;
        fail!(n, None, "the file ends inside its 5-line header");
    }
    let h = Header {
        keys: lines[1].split_whitespace().collect(),
        vals: lines[2].split_whitespace().collect(),
    };
    let rate = |r: &f64| r.is_finite() && *r > 0.0;
    let rate_hz = h.parse("DataRate", "a rate (frames per second)", rate)?;
    let camera_rate_hz = h.parse("CameraRate", "a rate (frames per second)", rate)?;
    let num_frames: usize = h.parse("NumFrames", "a count", |_| true)?;
    let num_markers: usize = h.parse("NumMarkers", "a count", |_| true)?;
    let unit = |u: &String| UNITS.contains(&u.to_ascii_lowercase().as_str());
    let units: String = h.parse("Units", "one of mm, cm, m", unit)?;
    let names = marker_names(lines[3], num_markers)?;
    check_axis_labels(lines[4], &names)?;

    let (mut frames, mut times) = (Vec::new(), Vec::new());
    let (mut first_frame, mut first_line) = (None, 0);
    let width = 2 + 3 * names.len();
    for (n, l) in lines.iter().enumerate().map(|(i, l)| (i + 1, l)).skip(5) {
        let cells: Vec<&str> = l.split('\t').map(str::trim).collect();
        // Blank lines (the one after the header, a final one) carry no frame.
        let Some(last) = cells.iter().rposition(|c| !c.is_empty()) else {
            continue;
        };
        // Real files pad rows with trailing tabs: empty cells past the last marker are no field.
        if cells.len() < width || last >= width {
            let got = if last >= width { last + 1 } else { cells.len() };
            fail!(n, None, "{got} fields where the header has {width}");
        }
        let Ok(frame) = cells[0].parse::<i64>() else {
            let c = quote(cells[0]);
            fail!(n, Some("Frame#"), "{c} is not a frame number");
        };
        let first = *first_frame.get_or_insert(frame);
        if first_line == 0 {
            first_line = n;
        }
        // Checked: a first frame near i64::MAX must not overflow.
        let expected = first.checked_add(frames.len() as i64);
        if expected != Some(frame) {
            let e = expected.map_or("none".into(), |e| e.to_string());
            let m = format!("frame {frame} where {e} was expected: frames must be consecutive");
            fail!(n, Some("Frame#"), "{m} from {first} (line {first_line})");
        }
        let Some(time) = value(cells[1]).map_err(|m| Error::at(n, Some("Time"), m))? else {
            fail!(n, Some("Time"), "a row needs its time");
        };
        let mut row = Vec::with_capacity(names.len());
        for (m, name) in names.iter().enumerate() {
            let c = 2 + 3 * m;
            let field = |a: usize| format!("{name} {}", ["X", "Y", "Z"][a]);
            let xyz = values3(n, [cells[c], cells[c + 1], cells[c + 2]], field)?;
            row.push(all3(xyz));
        }
        frames.push(row);
        times.push(time);
    }
    if frames.len() != num_frames {
        let has = match frames.len() {
            0 => "no data rows".to_owned(),
            k => format!("{k} data rows (from line {first_line})"),
        };
        let m = format!("the header says NumFrames {num_frames} but the file has {has}");
        fail!(3, Some("NumFrames"), "{m}");
    }
    // With no rows the first frame is the header's start frame, where `write` puts it.
    let start = h.parse("OrigDataStartFrame", "a frame", |_| true).ok();
    let first_frame = first_frame.or(start).unwrap_or(1);
    Ok(Trc {
        rate_hz,
        camera_rate_hz,
        units: units.to_ascii_lowercase(),
        names,
        first_frame,
        frames,
        times,
    })
}

/// The marker names of line 4 (`Frame# Time name _ _ name _ _ ...`), checked against NumMarkers.
fn marker_names(line: &str, num_markers: usize) -> Result<Vec<String>, Error> {
    let cells: Vec<&str> = line.split('\t').map(str::trim).collect();
    let head = |k: usize, label: &str| cells.get(k).is_some_and(|c| c.eq_ignore_ascii_case(label));
    if !(head(0, "Frame#") && head(1, "Time")) {
        fail!(4, None, "the marker-name line begins `Frame#\tTime`");
    }
    let (mut names, mut seen) = (Vec::new(), HashMap::new());
    for (c, &cell) in cells.iter().enumerate().skip(2) {
        if cell.is_empty() {
            continue;
        }
        // A name out of step with the X Y Z columns below it would take another marker's
        // coordinates: refused, not guessed.
        if (c - 2) % 3 != 0 {
            let m = format!("marker name {} is out of step", quote(cell));
            fail!(
                4,
                Some(&col(c)),
                "{m}: each name is followed by two empty cells"
            );
        }
        if let Some(first) = seen.insert(cell, c) {
            let (a, b) = (first + 1, c + 1);
            fail!(4, Some(cell), "marker named twice: columns {a} and {b}");
        }
        names.push(cell.to_owned());
    }
    if names.len() != num_markers {
        let got = names.len();
        let m =
            format!("the header says NumMarkers {num_markers} but the name line has {got} names");
        fail!(4, None, "{m}");
    }
    Ok(names)
}

/// Line 5: `X1 Y1 Z1 ...`, one triple per marker of line 4 and nothing more. Only the letters are
/// checked: they are what pairs a column with an axis.
fn check_axis_labels(line: &str, names: &[String]) -> Result<(), Error> {
    let cells: Vec<&str> = line.split('\t').map(str::trim).collect();
    for (m, name) in names.iter().enumerate() {
        for (a, axis) in ["X", "Y", "Z"].into_iter().enumerate() {
            let c = 2 + 3 * m + a;
            let got = cells.get(c).copied().unwrap_or("");
            if !got.get(..1).is_some_and(|p| p.eq_ignore_ascii_case(axis)) {
                let m = format!("expected `{axis}{}` (marker `{name}`)", m + 1);
                fail!(5, Some(&col(c)), "{m}, found {}", quote(got));
            }
        }
    }
    let width = 2 + 3 * names.len();
    if let Some(c) = cells.iter().skip(width).position(|c| !c.is_empty()) {
        let c = col(width + c);
        fail!(5, Some(&c), "labels for more markers than line 4 names");
    }
    Ok(())
}

/// Writes `t` as OpenSim writes TRC: tab separated, a blank line after the header, missing
/// samples (and samples with a non-finite coordinate, which readers drop or refuse) as empty
/// cells. `OrigDataRate`, `OrigDataStartFrame` and `OrigNumFrames` are written as `rate_hz`,
/// `first_frame` and the row count. Names must not hold tabs or line breaks, nor start or end
/// with whitespace, to read back as written.
///
/// # Panics
/// When `times` and `frames` differ in length, or a frame has not one entry per name.
pub fn write(t: &Trc) -> String {
    assert_eq!(t.times.len(), t.frames.len(), "one time per frame");
    let (n, m, units, first) = (t.frames.len(), t.names.len(), &t.units, t.first_frame);
    let (rate, cam) = (num(t.rate_hz), num(t.camera_rate_hz));
    let mut s = format!("PathFileType\t4\t(X/Y/Z)\t{FILE_NAME}\n{KEYS}\n");
    s += &format!("{rate}\t{cam}\t{n}\t{m}\t{units}\t{rate}\t{first}\t{n}\nFrame#\tTime");
    for name in &t.names {
        s += &format!("\t{name}\t\t");
    }
    s += "\n\t";
    for k in 1..=m {
        s += &format!("\tX{k}\tY{k}\tZ{k}");
    }
    s += "\n\n";
    for (k, (row, time)) in t.frames.iter().zip(&t.times).enumerate() {
        assert_eq!(row.len(), m, "frame {k} needs one sample per marker");
        s += &format!("{}\t{}", first + k as i64, num(*time));
        for sample in row {
            s += &format!("\t{}", write3(*sample).join("\t"));
        }
        s += "\n";
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = "PathFileType\t4\t(X/Y/Z)\tt.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n100\t100\t2\t2\tMM\t100\t1\t2\nFrame#\tTime\ta\t\t\tb\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n\n1\t0\t1\t2\t3\t\t\t\n2\t0.01\t4\t5\t6\tNaN\t7\t8\t\t\n";

    /// Edits of `TINY`, one a line, `from | to | what the error must say`; `\t`, `\n` are escapes.
    const REFUSED: &str = r"
\t2\t2\tMM | \t2\t4\tMM | line 4: the header says NumMarkers 4 but the name line has 2 names
\t2\t2\tMM | \t3\t2\tMM | line 3, field `NumFrames`: the header says NumFrames 3 but the file has 2 data rows (from line 7)
MM | inch | line 3, field `Units`: `inch` is not one of mm, cm, m
100\t100\t2 | 100\t0\t2 | line 3, field `CameraRate`: `0` is not a rate
a\t\t\tb | a\tb\t\t | line 4, field `column 4`: marker name `b` is out of step
\t\t\tb | \t\t\ta | line 4, field `a`: marker named twice: columns 3 and 6
Y2 | Q2 | line 5, field `column 7`: expected `Y2` (marker `b`), found `Q2`
Z2 | Z2\tX3 | line 5, field `column 9`: labels for more markers than line 4 names
\t1\t2\t3\t | \t1\t2\t | line 7: 7 fields where the header has 8
\t8\t\t\n | \t8\t9\n | line 8: 9 fields where the header has 8
\t5\t | \t5,1\t | line 8, field `a Y`: `5,1` is not a number
\t5\t | \tinf\t | line 8, field `a Y`: `inf` is not a finite number
\n2\t0.01 | \n3\t0.01 | line 8, field `Frame#`: frame 3 where 2 was expected
\n2\t0.01 | \n2\t | line 8, field `Time`: a row needs its time
\n2\t0.01 | \nlast\t0.01 | line 8, field `Frame#`: `last` is not a frame number
DataRate | Rate | line 2: no `DataRate` key
\tOrigNumFrames\n100\t100\t2\t2\tMM\t100\t1\t2 | \tOrigNumFrames\n100\t100\t2\t2 | line 3, field `Units`: fewer values than line 2 has keys
Frame#\tTime\ta | Frame#\ta | line 4: the marker-name line begins `Frame#\tTime`
\nFrame# | \n\n\nFrame# | line 4: the marker-name line begins
\n\t\tX1 | \n\t\t | line 5, field `column 3`: expected `X1`
PathFileType | Path | line 1: a TRC file begins `PathFileType`
";

    #[test]
    fn reads_missing_samples_and_units() {
        let t = read(TINY).unwrap();
        assert_eq!((t.units.as_str(), t.first_frame), ("mm", 1));
        assert_eq!(
            (t.rate_hz, t.camera_rate_hz, t.times.clone()),
            (100.0, 100.0, vec![0.0, 0.01])
        );
        let a = Some([1.0, 2.0, 3.0]);
        assert_eq!(
            t.frames,
            vec![vec![a, None], vec![Some([4.0, 5.0, 6.0]), None]]
        );
    }

    #[test]
    fn round_trips_bit_for_bit() {
        let mut t = read(TINY).unwrap();
        t.frames[1][1] = Some([0.1 + 0.2, -0.0, 5e-324]);
        t.first_frame = -3;
        // Debug prints each f64 in its shortest round-trip form, -0.0 included: equal text is
        // equal bits.
        assert_eq!(format!("{:?}", read(&write(&t)).unwrap()), format!("{t:?}"));
        t.frames.clear();
        t.times.clear();
        assert_eq!(read(&write(&t)).unwrap(), t);
    }

    #[test]
    fn refuses_with_line_and_field() {
        let unescape = |s: &str| s.replace("\\t", "\t").replace("\\n", "\n");
        for case in REFUSED.lines().filter(|l| !l.is_empty()) {
            let [from, to, want] = [0, 1, 2].map(|k| unescape(case.split(" | ").nth(k).unwrap()));
            assert!(TINY.contains(&from), "{case}");
            let got = read(&TINY.replacen(&from, &to, 1)).unwrap_err().to_string();
            assert!(got.contains(&want), "{case}\n  got: {got}");
        }
        let short = read("PathFileType\t4\n").unwrap_err().to_string();
        assert_eq!(short, "line 3: the file ends inside its 5-line header");
    }
}
