//! DeepLabCut 2D detection CSVs (one file per camera): this file owns reading them, and writing
//! the single-animal layout for synthetic test captures.
//!
//! Layout: the header rows `scorer,<name>,...`, in the multi-animal layout `individuals,<id>,...`,
//! then `bodyparts,<part>,...` (each part three times) and `coords,x,y,likelihood,...`; then one
//! row per image, `index,x,y,likelihood,...`. The index is a frame number or an image path such
//! as `labeled-data/v/img0012.png` (the frame is then the number in the file name); DeepLabCut
//! 2.2+ may split the path over several index columns (`labeled-data,v,img0012.png`), which the
//! coords row shows by leading empty cells. Empty (or NaN) cells are missing.
//!
//! Coordinates are DeepLabCut's: pixels, origin at the top-left corner of the image, x to the
//! right, y down, the centre of the first pixel at (0, 0). Likelihoods are kept as read: a
//! threshold is the caller's choice ([`below`] counts what one would drop).

use std::collections::HashMap;

use csv::StringRecord;

use super::{Error, all3, col, csv_rows, quote, to_csv, values3, write3};

/// The coords of each bodypart's three columns, in order.
const COORDS: [&str; 3] = ["x", "y", "likelihood"];

/// One detection file.
#[derive(Debug, Clone, PartialEq)]
pub struct Dlc {
    /// The network that made the detections (the `scorer` row).
    pub scorer: String,
    /// The points, in column order: the bodypart, or `individual/bodypart` when the file has
    /// more than one individual.
    pub parts: Vec<String>,
    /// The frame of each row.
    pub frames: Vec<usize>,
    /// The detections, `[row][part]`; `None` where a part is missing.
    pub samples: Vec<Vec<Option<DlcSample>>>,
}

/// One detection of one point in one image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DlcSample {
    /// Pixel position: top-left origin, first pixel centre at (0, 0).
    pub xy: [f64; 2],
    /// The network's confidence, in 0..=1.
    pub likelihood: f64,
}

/// Reads a DeepLabCut CSV, single- or multi-animal. A point with any of x, y, likelihood empty
/// is missing. In the multi-animal layout, DeepLabCut's unique bodyparts (individual `single`)
/// count as an individual of their own: `single/<part>`. Errors name the line and field: a coords row not in x,y,likelihood triples, a
/// bodypart (or individual) not repeated over its three columns, a row with the wrong number of
/// fields, a cell that is not a number, a likelihood outside 0..=1.
pub fn read(text: &str) -> Result<Dlc, Error> {
    let mut rows = csv_rows(text);
    let mut labels = vec!["scorer", "bodyparts", "coords"];
    let mut head: Vec<(usize, StringRecord)> = Vec::with_capacity(4);
    while head.len() < labels.len() {
        let after = head.last().map_or(0, |(l, _)| *l);
        let Some(row) = rows.next() else {
            let label = labels[head.len()];
            fail!(after + 1, None, "the file ends before the `{label}` row");
        };
        let (n, rec) = row?;
        // The multi-animal layout has a row more, second.
        if head.len() == 1 && rec[0].eq_ignore_ascii_case("individuals") {
            labels.insert(1, "individuals");
        }
        let label = labels[head.len()];
        if !rec[0].eq_ignore_ascii_case(label) {
            let q = quote(&rec[0]);
            fail!(n, None, "expected the `{label}` header row, found {q}");
        }
        if let Some((_, s)) = head.first()
            && s.len() != rec.len()
        {
            let (got, want) = (rec.len(), s.len());
            fail!(n, None, "{got} fields where the scorer row has {want}");
        }
        head.push((n, rec));
    }
    let individuals = (labels.len() == 4).then(|| &head[1]);
    let [(l_s, scorer), (l_b, parts), (l_c, coords)] =
        [0, labels.len() - 2, labels.len() - 1].map(|i| (head[i].0, &head[i].1));
    let width = scorer.len();
    // Index columns are those left of the first coords label: one, or three in DeepLabCut 2.2+.
    let Some(k) = (1..width).find(|&c| !coords[c].is_empty()) else {
        fail!(l_c, None, "the coords row names no columns");
    };
    let triples = "the coords row must be x,y,likelihood triples";
    if (width - k) % 3 != 0 {
        fail!(l_c, None, "{} coordinate columns: {triples}", width - k);
    }
    let mut names = Vec::new();
    for c0 in (k..width).step_by(3) {
        if let Some(a) = (0..3).find(|&a| !coords[c0 + a].eq_ignore_ascii_case(COORDS[a])) {
            let (got, want) = (quote(&coords[c0 + a]), COORDS[a]);
            let m = format!("{got} where `{want}` is expected");
            fail!(l_c, Some(&col(c0 + a)), "{m}: {triples}");
        }
        let ind = individuals.map(|(l, r)| triple(*l, r, c0, "individual"));
        names.push((ind.transpose()?, triple(l_b, parts, c0, "bodypart")?));
    }
    // One scorer per file: a `Dlc` has room for one, and DeepLabCut writes one.
    if let Some(c) = (k..width).find(|&c| scorer[c] != scorer[k]) {
        let m = format!("scorer {} where column {} says", quote(&scorer[c]), k + 1);
        fail!(l_s, Some(&col(c)), "{m} {}", quote(&scorer[k]));
    }
    let multi = names.iter().any(|(i, _)| *i != names[0].0);
    let name = |(i, p): (Option<String>, String)| match i {
        Some(i) if multi => format!("{i}/{p}"),
        _ => p,
    };
    let names: Vec<String> = names.into_iter().map(name).collect();
    let mut seen = HashMap::new();
    for (p, name) in names.iter().enumerate() {
        if let Some(q) = seen.insert(name, p) {
            let m = format!("point {} is named twice", quote(name));
            let at = col(k + 3 * q);
            fail!(l_b, Some(&col(k + 3 * p)), "{m} (also at {at})");
        }
    }

    let (mut frames, mut samples) = (Vec::new(), Vec::new());
    for row in rows {
        let (n, rec) = row?;
        if rec.len() != width {
            let got = rec.len();
            fail!(n, None, "{got} fields where the header has {width}");
        }
        frames.push(frame_of(n, &rec[k - 1], k)?);
        let mut points = Vec::with_capacity(names.len());
        for (p, name) in names.iter().enumerate() {
            let c = k + 3 * p;
            let field = |a: usize| format!("{name} {}", COORDS[a]);
            let v = values3(n, [&rec[c], &rec[c + 1], &rec[c + 2]], field)?;
            if let Some(l) = v[2]
                && !(0.0..=1.0).contains(&l)
            {
                let q = quote(&rec[c + 2]);
                fail!(n, Some(&field(2)), "{q} is outside 0..=1");
            }
            points.push(all3(v).map(|[x, y, likelihood]| DlcSample {
                xy: [x, y],
                likelihood,
            }));
        }
        samples.push(points);
    }
    let scorer = scorer[k].to_owned();
    Ok(Dlc {
        scorer,
        parts: names,
        frames,
        samples,
    })
}

/// The name a header row gives columns `c0..c0 + 3`, which must be the same three times.
fn triple(line: usize, rec: &StringRecord, c0: usize, what: &str) -> Result<String, Error> {
    let name = &rec[c0];
    if name.is_empty() {
        fail!(line, Some(&col(c0)), "no {what} named for this triple");
    }
    if let Some(c) = (c0 + 1..c0 + 3).find(|&c| rec[c] != *name) {
        let m = format!("{what} {} is followed by {}", quote(name), quote(&rec[c]));
        let at = col(c);
        fail!(line, Some(&at), "{m}: each {what} is written three times");
    }
    Ok(name.to_owned())
}

/// The frame of a row from its (last) index cell: a frame number, or the last number in an
/// image's file name (`img0012.png` is frame 12). A path needs an extension that begins with a
/// letter, so `-1` or `1.5` are refused rather than read as frame 1.
fn frame_of(line: usize, cell: &str, index_columns: usize) -> Result<usize, Error> {
    if index_columns == 1
        && let Ok(f) = cell.parse::<usize>()
    {
        return Ok(f);
    }
    let file = cell.rsplit(['/', '\\']).next().unwrap_or(cell);
    let image = |ext: &str| ext.starts_with(|c: char| c.is_ascii_alphabetic());
    let stem = file.rsplit_once('.').filter(|(_, ext)| image(ext));
    let digits = stem.and_then(|(s, _)| {
        let end = s.bytes().rposition(|b| b.is_ascii_digit())? + 1;
        let start = s[..end].bytes().rposition(|b| !b.is_ascii_digit());
        s[start.map_or(0, |p| p + 1)..end].parse::<usize>().ok()
    });
    let Some(f) = digits else {
        let m = format!(
            "{} is neither a frame number nor an image name with one",
            quote(cell)
        );
        fail!(line, Some("index"), "{m}");
    };
    Ok(f)
}

/// Writes `d` in the single-animal layout, one index column of frame numbers: points named
/// `individual/part` keep that name as their bodypart. Missing samples, and samples with a
/// non-finite value, are written as empty cells. A `Dlc` with no parts writes a file that
/// [`read`] refuses (it names no columns).
///
/// # Panics
/// When `frames` and `samples` differ in length, or a row has not one entry per part.
pub fn write(d: &Dlc) -> String {
    assert_eq!(d.frames.len(), d.samples.len(), "one frame per row");
    let n = d.parts.len();
    let head = |label: &str, cells: Vec<String>| [vec![label.to_owned()], cells].concat();
    let parts = d.parts.iter().flat_map(|p| vec![p.clone(); 3]).collect();
    let coords = COORDS.repeat(n).into_iter().map(str::to_owned).collect();
    let scorer = vec![d.scorer.clone(); 3 * n];
    let mut records = vec![
        head("scorer", scorer),
        head("bodyparts", parts),
        head("coords", coords),
    ];
    for (r, (frame, row)) in d.frames.iter().zip(&d.samples).enumerate() {
        assert_eq!(row.len(), n, "row {r} needs one sample per part");
        let cells = row
            .iter()
            .flat_map(|s| write3(s.map(|s| [s.xy[0], s.xy[1], s.likelihood])));
        records.push(head(&frame.to_string(), cells.collect()));
    }
    to_csv(records)
}

/// How many samples have a likelihood under `threshold` (missing samples are not counted).
pub fn below(d: &Dlc, threshold: f64) -> usize {
    let all = d.samples.iter().flatten().flatten();
    all.filter(|s| s.likelihood < threshold).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SINGLE: &str = "scorer,DLC_resnet50,DLC_resnet50,DLC_resnet50,DLC_resnet50,DLC_resnet50,DLC_resnet50\nbodyparts,wrist,wrist,wrist,tip,tip,tip\ncoords,x,y,likelihood,x,y,likelihood\n0,10.5,20.25,0.99,,,\n1,11,21,0.3,5,6,1\n";

    /// Edits of `SINGLE`, one a line, `from | to | what the error must say`.
    const REFUSED: &str = r"
y,likelihood,x,y,likelihood | y,x,y,x,y | line 3, field `column 4`: `x` where `likelihood` is expected
wrist,tip,tip | tip,tip,tip | line 2, field `column 4`: bodypart `wrist` is followed by `tip`
bodyparts,wrist | bodyparts, | line 2, field `column 2`: no bodypart named
,tip,tip,tip | ,wrist,wrist,wrist | line 2, field `column 5`: point `wrist` is named twice (also at column 2)
0.3, | 1.5, | line 5, field `wrist likelihood`: `1.5` is outside 0..=1
0.3, | -0.001, | line 5, field `wrist likelihood`: `-0.001` is outside 0..=1
0.99,,,\n | 0.99,,\n | line 4: 6 fields where the header has 7
,11, | ,eleven, | line 5, field `wrist x`: `eleven` is not a number
\n1,11 | \n-1,11 | line 5, field `index`: `-1` is neither a frame number
,DLC_resnet50\nbody | ,other\nbody | line 1, field `column 7`: scorer `other` where column 2 says `DLC_resnet50`
coords | coord | line 3: expected the `coords` header row, found `coord`
,tip,tip,tip | ,tip,tip | line 2: 6 fields where the scorer row has 7
\ncoords,x,y,likelihood,x,y,likelihood\n0,10.5,20.25,0.99,,,\n1,11,21,0.3,5,6,1\n | \n | line 3: the file ends before the `coords` row
";

    #[test]
    fn reads_single_animal_and_counts_below() {
        let d = read(SINGLE).unwrap();
        assert_eq!(
            (d.scorer.as_str(), d.frames.clone()),
            ("DLC_resnet50", vec![0, 1])
        );
        assert_eq!(d.parts, ["wrist", "tip"]);
        let wrist = DlcSample {
            xy: [10.5, 20.25],
            likelihood: 0.99,
        };
        assert_eq!(d.samples[0], [Some(wrist), None]);
        assert_eq!((below(&d, 0.5), below(&d, 1.0), below(&d, 0.0)), (1, 2, 0));
        // Debug text of f64s is their shortest round-trip form: equal text, equal bits.
        assert_eq!(format!("{:?}", read(&write(&d)).unwrap()), format!("{d:?}"));
    }

    #[test]
    fn reads_multi_animal_and_image_paths() {
        let multi = "scorer,s,s,s,s,s,s\nindividuals,bird1,bird1,bird1,bird2,bird2,bird2\nbodyparts,wrist,wrist,wrist,wrist,wrist,wrist\ncoords,x,y,likelihood,x,y,likelihood\nlabeled-data/v/img0012.png,1,2,0.5,3,4,0.25\n";
        let d = read(multi).unwrap();
        assert_eq!(
            (d.parts.clone(), d.frames.clone()),
            (vec!["bird1/wrist".into(), "bird2/wrist".into()], vec![12])
        );
        assert_eq!(
            read(&multi.replace("bird2", "bird1")).unwrap_err().line(),
            Some(3)
        );
        let one = multi
            .replace("bird2", "bird1")
            .replace("wrist,wrist,wrist\nc", "tip,tip,tip\nc");
        assert_eq!(read(&one).unwrap().parts, ["wrist", "tip"]);
        let split = "scorer,,,s,s,s\nbodyparts,,,tip,tip,tip\ncoords,,,x,y,likelihood\nlabeled-data,v,img7.jpg,1,2,0.5\n";
        assert_eq!(read(split).unwrap().frames, [7]);
        let pairs = read("scorer,s,s\nbodyparts,a,a\ncoords,x,y\n")
            .unwrap_err()
            .to_string();
        assert!(pairs.contains(
            "line 3: 2 coordinate columns: the coords row must be x,y,likelihood triples"
        ));
        let e = read(&split.replace("img7.jpg", "7"))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("line 4, field `index`: `7` is neither a frame number"),
            "{e}"
        );
    }

    #[test]
    fn refuses_with_line_and_field() {
        let unescape = |s: &str| s.replace("\\n", "\n");
        for case in REFUSED.lines().filter(|l| !l.is_empty()) {
            let [from, to, want] = [0, 1, 2].map(|k| unescape(case.split(" | ").nth(k).unwrap()));
            assert!(SINGLE.contains(&from), "{case}");
            let got = read(&SINGLE.replacen(&from, &to, 1))
                .unwrap_err()
                .to_string();
            assert!(got.contains(&want), "{case}\n  got: {got}");
        }
    }
}
