use std::path::Path;

use super::*;

fn both(text: &str, has_header: bool) -> (Result<Table>, Result<Table>) {
    let path = Path::new("t.csv");
    assert!(lines::can_parse(text.as_bytes()), "{text:?}");
    (
        lines::parse(path, text.as_bytes(), has_header),
        parse_quoted(path, text.as_bytes(), has_header),
    )
}

fn same(a: &Table, b: &Table) {
    assert_eq!(a.header, b.header);
    assert_eq!(a.lines.len(), b.lines.len());
    if let Some(k) = (0..a.lines.len()).find(|&k| a.lines[k] != b.lines[k]) {
        panic!("row {k}: line {} against {}", a.lines[k], b.lines[k]);
    }
    let bits = |t: &Table| -> Vec<Vec<u64>> {
        t.rows
            .iter()
            .map(|r| r.iter().map(|v| v.to_bits()).collect())
            .collect()
    };
    assert_eq!(bits(a), bits(b));
}

#[test]
fn the_line_parser_reads_what_the_csv_crate_reads() {
    for (text, has_header) in [
        ("a,b\n1,2\n3,4\n", true),
        ("a,b\n1,2\n3,4", true),
        ("\n\n a , b \n\n1 , 2\n,\n  ,  \nNaN,nan\n,5\n", true),
        ("a,b\r\n1,2\r\n\r\n3,4\r\n", true),
        ("a,b,\n1,2,\n", true),
        ("1,2\n3,4\n", false),
        ("\u{a0}1\u{a0},\u{2003}2\n3,4\n", false),
        ("a\u{a0},b\n1,\u{a0}\n", true),
        ("a;b\n1;2\n", true),
        ("x\tb\n", true),
        ("1,2\n3,4\n", true),
        ("a,b\n1,2\n3\n", true),
        ("a,b\n1,2\n3,x\n", true),
        ("a,b\n1,x,3\n", true),
        ("a,b\n1,inf\n", true),
        ("a,b\n1,1e13\n", true),
        ("1,2\n1,2,3\n", false),
        ("1,2\n1,y\n", false),
        ("", true),
        ("\n\n", true),
        ("\n\n", false),
        ("a,b\n", true),
        // Cells the one-pass reader of plain rows hands back to `read_cells`.
        ("a,b\n1,NaNx\n", true),
        ("a,b\n-nan,1.5e3\n", true),
        ("a,b\nnan,INF\n", true),
        ("a,b\n1e,2\n", true),
        ("a,b\n1,2,\n", true),
        ("a,b\n1,2,3\n", true),
        ("a,b\n 1,2 \n", true),
        ("a,b\n.5,+1\n", true),
        ("a,b\n1e12,-1e12\n", true),
        ("a,b\n1,-1.0000001e12\n", true),
        ("a,b\nNaN,NaN\n,\n", true),
        ("a\nNaN\n\n1\n", true),
        ("a\n\n", true),
        ("1\n\n2\n", false),
    ] {
        match both(text, has_header) {
            (Ok(a), Ok(b)) => same(&a, &b),
            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string(), "{text:?}"),
            (a, b) => panic!(
                "{text:?}: lines {:?}, csv {:?}",
                a.map(|t| t.rows.len()),
                b.map(|t| t.rows.len())
            ),
        }
    }
}

#[test]
fn rows_after_blank_lines_and_in_crlf_files_name_their_own_lines() {
    for (text, header_line, lines) in [
        ("\n\n a , b \n\n1 , 2\n\n\n3,4\n", 3, vec![5, 8]),
        ("a,b\r\n1,2\r\n\r\n3,4\r\n", 1, vec![2, 4]),
    ] {
        let (a, b) = both(text, true);
        let (a, b) = (a.unwrap(), b.unwrap());
        assert_eq!(a.lines, lines, "{text:?}");
        assert_eq!(b.lines, lines, "{text:?}");
        // The header's line shows in the error of a header of numbers.
        let numbers = text.replace(" a , b ", "1,2").replace("a,b", "1,2");
        let e = parse(Path::new("h.csv"), numbers.as_bytes(), true)
            .err()
            .unwrap();
        assert!(
            e.to_string()
                .starts_with(&format!("h.csv, line {header_line}:")),
            "{e}"
        );
    }
}

#[test]
fn quotes_and_lone_carriage_returns_go_to_the_csv_crate() {
    assert!(!lines::can_parse(b"\"a,1\",b\n1,2\n"));
    assert!(!lines::can_parse(b"a,b\r1,2\r"));
    assert!(lines::can_parse(b"a,b\r\n1,2\r\n"));
    let t = parse(Path::new("q.csv"), b"\"a,1\",b\n1,2\n", true).unwrap();
    assert_eq!(t.header, ["a,1", "b"]);
}

/// A table of `rows` rows of 40 cells with a header, about 25 MB for 30,000 rows, so that it
/// is parsed in blocks; `bad(row)` may replace a row's text.
fn big(rows: usize, bad: impl Fn(usize) -> Option<String>) -> String {
    let mut s: String = (0..40).map(|k| format!("c{k},")).collect();
    s.pop();
    s.push('\n');
    for r in 0..rows {
        if r % 1000 == 7 {
            s.push('\n');
        }
        match bad(r) {
            Some(line) => s += &line,
            None => {
                for k in 0..40 {
                    if (r + k) % 13 == 0 {
                        s += "NaN,";
                    } else {
                        s += &format!("{},", (r * 40 + k) as f64 * 0.012_345_678_901);
                    }
                }
                s.pop();
            }
        }
        s.push('\n');
    }
    s
}

/// The file line of data row `r` in `big`: the header, the row, and a blank line before every
/// thousandth row from row 7 on.
fn line_of(r: usize) -> usize {
    2 + r + (r + 1000 - 7) / 1000
}

#[test]
fn a_large_file_parses_in_blocks_to_the_same_table() {
    let text = big(30_000, |_| None);
    assert!(text.len() > lines::PARALLEL_FROM * 2);
    let (a, b) = both(&text, true);
    let (a, b) = (a.unwrap(), b.unwrap());
    same(&a, &b);
    assert_eq!(a.rows.len(), 30_000);
    assert_eq!(a.lines[29_999], line_of(29_999));
}

#[test]
fn a_bad_cell_deep_in_a_large_file_names_its_line() {
    // Beyond the first block, after blank lines, with either line ending.
    for (r, crlf) in [(5, false), (12_345, false), (29_998, false), (23_456, true)] {
        let mut text = big(30_000, |k| {
            (k == r).then(|| "1,".repeat(20) + "oops" + &",2".repeat(19))
        });
        if crlf {
            text = text.replace('\n', "\r\n");
        }
        assert!(text.len() > 8 << 20);
        let e = parse(Path::new("big.csv"), text.as_bytes(), true)
            .err()
            .unwrap()
            .to_string();
        let want = format!(
            "big.csv, line {}, field `c20`: `oops` is not a number",
            line_of(r)
        );
        assert_eq!(e, want);
        // The csv crate, reading the file in one piece, counts the same line.
        let q = parse_quoted(Path::new("big.csv"), text.as_bytes(), true)
            .err()
            .unwrap();
        assert_eq!(q.to_string(), want);
    }
}

#[test]
fn the_first_bad_row_of_a_large_file_is_the_one_named() {
    // A short row in an early block and a bad cell in a later one: the short row is reported.
    let text = big(30_000, |k| match k {
        20_000 => Some("1,2".into()),
        25_000 => Some("x,".repeat(39) + "x"),
        _ => None,
    });
    let e = parse(Path::new("big.csv"), text.as_bytes(), true)
        .err()
        .unwrap()
        .to_string();
    assert_eq!(
        e,
        format!(
            "big.csv, line {}: 2 fields where the header has 40",
            line_of(20_000)
        )
    );
}

#[test]
fn a_mapped_file_is_the_file_and_its_bad_cell_keeps_its_line() {
    // Over 32 MB, so that the file is mapped rather than read; CRLF and blank lines, and
    // the bad cell near the end, far past the first block.
    let r = 77_000;
    let text = big(80_000, |k| {
        (k == r).then(|| "1,".repeat(20) + "oops" + &",2".repeat(19))
    })
    .replace('\n', "\r\n");
    assert!(text.len() as u64 > 32 << 20);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big_xypts.csv");
    std::fs::write(&path, &text).unwrap();
    assert!(*crate::formats::read_bytes(&path).unwrap() == *text.as_bytes());
    let e = read(&path, true).err().unwrap().to_string();
    assert_eq!(
        e,
        format!(
            "{}, line {}, field `c20`: `oops` is not a number",
            path.display(),
            line_of(r)
        )
    );
}
