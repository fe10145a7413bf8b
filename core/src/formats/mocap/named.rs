//! CSVs of named 3D columns: this file owns reading them (and writing them, for tests and
//! exports). A header row names the columns; each later row is one frame. A pattern such as
//! `{name}_rot_xyz_{axis}` says which columns hold which landmark: `{name}` is the landmark,
//! `{axis}` one character, `1` `2` `3` or `x` `y` `z` (any case; the two spellings may mix).
//! Columns the pattern does not match (`frame`, `time`, ...) are ignored.

use std::collections::HashMap;

use super::{Error, all3, clip, csv_rows, quote, to_csv, values3, write3};

/// The axes as [`write`] spells them (a reader also takes them upper case).
const AXES: [char; 3] = ['x', 'y', 'z'];
/// The axes' other spelling, which a reader accepts as well.
const DIGITS: [char; 3] = ['1', '2', '3'];

/// The landmarks of one file.
#[derive(Debug, Clone, PartialEq)]
pub struct Named {
    /// The landmark names, in the order the header first names them.
    pub names: Vec<String>,
    /// The samples, `[frame][landmark]`; `None` where any of the three axes is missing.
    pub frames: Vec<Vec<Option<[f64; 3]>>>,
}

/// A column pattern, split at its two placeholders.
struct Pattern<'p> {
    /// Whether `{name}` comes before `{axis}`.
    name_first: bool,
    /// The literal text before the first placeholder, between the two, and after the second.
    pre: &'p str,
    mid: &'p str,
    post: &'p str,
}

impl<'p> Pattern<'p> {
    /// Parses a pattern: exactly one `{name}` and one `{axis}`, in either order.
    fn parse(p: &'p str) -> Result<Self, Error> {
        let pattern = clip(p, 80);
        for ph in ["{name}", "{axis}"] {
            let message = match p.matches(ph).count() {
                1 => continue,
                0 => format!("it has no `{ph}` (a pattern needs both, as in `{{name}}_{{axis}}`)"),
                k => format!("it has `{ph}` {k} times; it takes one"),
            };
            return Err(Error::Pattern { pattern, message });
        }
        // Both placeholders are present once (checked above), and cannot overlap.
        let (n, a) = (p.find("{name}").unwrap_or(0), p.find("{axis}").unwrap_or(0));
        let (first, second) = (n.min(a), n.max(a));
        Ok(Pattern {
            name_first: n < a,
            pre: &p[..first],
            mid: &p[first + 6..second],
            post: &p[second + 6..],
        })
    }

    /// The landmark and axis (0, 1, 2) that `col` names, when it matches. The axis is one
    /// character, so a match is unique even when names hold the pattern's literal text.
    fn matches<'c>(&self, col: &'c str) -> Option<(&'c str, usize)> {
        let inner = col.strip_prefix(self.pre)?.strip_suffix(self.post)?;
        let mut chars = inner.chars();
        let (name, axis) = if self.name_first {
            let axis = chars.next_back()?;
            (chars.as_str().strip_suffix(self.mid)?, axis)
        } else {
            let axis = chars.next()?;
            (chars.as_str().strip_prefix(self.mid)?, axis)
        };
        let lower = axis.to_ascii_lowercase();
        let axis = (0..3).find(|&a| lower == AXES[a] || lower == DIGITS[a])?;
        (!name.is_empty()).then_some((name, axis))
    }

    /// The column the pattern gives `name` and `axis`.
    fn column(&self, name: &str, axis: char) -> String {
        match self.name_first {
            true => format!("{}{name}{}{axis}{}", self.pre, self.mid, self.post),
            false => format!("{}{axis}{}{name}{}", self.pre, self.mid, self.post),
        }
    }
}

/// Reads a named-column CSV, mapping columns to landmarks by `pattern`. Errors: a pattern
/// without both `{name}` and `{axis}`, a header where no column matches, a landmark lacking one
/// of its axes (named, with the axis), a column given twice, a row with the wrong number of
/// fields, a cell that is not a number (all naming line and field). Empty or NaN cells are
/// missing; a sample with any axis missing is missing as a whole.
pub fn read(text: &str, pattern: &str) -> Result<Named, Error> {
    let pat = Pattern::parse(pattern)?;
    let mut rows = csv_rows(text);
    let Some(first) = rows.next() else {
        fail!(1, None, "the file is empty: it needs a header row");
    };
    let (l_h, header) = first?;
    let (mut names, mut slots) = (Vec::<String>::new(), Vec::<[Option<usize>; 3]>::new());
    let mut index = HashMap::new();
    for (c, col) in header.iter().enumerate() {
        let Some((name, axis)) = pat.matches(col) else {
            continue;
        };
        let id = *index.entry(name).or_insert_with(|| {
            names.push(name.to_owned());
            slots.push([None; 3]);
            names.len() - 1
        });
        if let Some(prev) = slots[id][axis].replace(c) {
            let m = format!("axis {} of landmark {}", AXES[axis], quote(name));
            fail!(
                l_h,
                Some(col),
                "{} gives the {m}, as {} does",
                super::col(c),
                super::col(prev)
            );
        }
    }
    if names.is_empty() {
        let (p, example) = (clip(pattern, 80), pat.column("wrist", 'x'));
        fail!(
            l_h,
            None,
            "no column matches the pattern `{p}` (such as `{example}`)"
        );
    }
    let mut cols = Vec::with_capacity(names.len());
    for (name, s) in names.iter().zip(&slots) {
        match *s {
            [Some(x), Some(y), Some(z)] => cols.push([x, y, z]),
            _ => {
                let a = s.iter().position(Option::is_none).unwrap_or(0);
                let (x, one) = (pat.column(name, AXES[a]), pat.column(name, DIGITS[a]));
                let m = format!("landmark {} has no {} axis", quote(name), AXES[a]);
                fail!(l_h, None, "{m}: no column `{x}` or `{one}`");
            }
        }
    }
    let mut frames = Vec::new();
    for r in rows {
        let (n, rec) = r?;
        if rec.len() != header.len() {
            let (got, want) = (rec.len(), header.len());
            fail!(n, None, "{got} fields where the header has {want}");
        }
        let mut row = Vec::with_capacity(cols.len());
        for &[x, y, z] in &cols {
            let field = |a: usize| header[[x, y, z][a]].to_owned();
            row.push(all3(values3(n, [&rec[x], &rec[y], &rec[z]], field)?));
        }
        frames.push(row);
    }
    Ok(Named { names, frames })
}

/// Writes `n` as a named-column CSV: a `frame` column (the row number from 0), then the
/// columns `pattern` gives each landmark with axes `x`, `y`, `z`. Missing samples, and samples
/// with a non-finite value, are empty cells. Names must be distinct and not start or end with
/// whitespace to read back as written.
///
/// # Panics
/// When a frame has not one entry per name.
pub fn write(n: &Named, pattern: &str) -> Result<String, Error> {
    let pat = Pattern::parse(pattern)?;
    let columns = n
        .names
        .iter()
        .flat_map(|name| AXES.map(|a| pat.column(name, a)));
    let mut records = vec![["frame".to_owned()].into_iter().chain(columns).collect()];
    for (f, row) in n.frames.iter().enumerate() {
        assert_eq!(row.len(), n.names.len(), "frame {f}: one sample per name");
        let cells = row.iter().flat_map(|s| write3(*s));
        records.push([f.to_string()].into_iter().chain(cells).collect::<Vec<_>>());
    }
    Ok(to_csv(records))
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROT: &str = "frame,time,wrist_rot_xyz_1,wrist_rot_xyz_2,wrist_rot_xyz_3,elbow_rot_xyz_X,elbow_rot_xyz_Y,elbow_rot_xyz_Z\n0,0,1,2,3,4,5,6\n1,0.002,7,,9,NaN,nan,NaN\n";

    /// The error message reading `text` with `pattern` gives.
    fn err(text: &str, pattern: &str) -> String {
        read(text, pattern).unwrap_err().to_string()
    }

    #[test]
    fn reads_both_axis_spellings() {
        let n = read(ROT, "{name}_rot_xyz_{axis}").unwrap();
        assert_eq!(n.names, ["wrist", "elbow"]);
        assert_eq!(
            n.frames,
            vec![
                vec![Some([1.0, 2.0, 3.0]), Some([4.0, 5.0, 6.0])],
                vec![None, None]
            ]
        );
        let back = read(
            &write(&n, "{name}_rot_xyz_{axis}").unwrap(),
            "{name}_rot_xyz_{axis}",
        )
        .unwrap();
        assert_eq!(back, n);
        let first = read("t,x_a_b,y_a_b,z_a_b\n0,1,2,3\n", "{axis}_{name}").unwrap();
        assert_eq!(
            (first.names, first.frames),
            (vec!["a_b".to_owned()], vec![vec![Some([1.0, 2.0, 3.0])]])
        );
    }

    #[test]
    fn refuses_bad_patterns_and_headers() {
        assert!(err(ROT, "{name}_rot").contains("pattern `{name}_rot`: it has no `{axis}`"));
        assert!(err(ROT, "{name}{name}{axis}").contains("it has `{name}` 2 times"));
        assert!(
            err(ROT, "{name}.{axis}")
                .contains("line 1: no column matches the pattern `{name}.{axis}`")
        );
        let e = err(
            &ROT.replace(",elbow_rot_xyz_Y", ",elbow_rot_xyz_W"),
            "{name}_rot_xyz_{axis}",
        );
        assert!(e.contains("line 1: landmark `elbow` has no y axis: no column `elbow_rot_xyz_y` or `elbow_rot_xyz_2`"), "{e}");
        let e = err(
            &ROT.replace("elbow_rot_xyz_X", "wrist_rot_xyz_x"),
            "{name}_rot_xyz_{axis}",
        );
        assert!(e.contains("field `wrist_rot_xyz_x`: column 6 gives the axis x of landmark `wrist`, as column 3 does"), "{e}");
    }

    #[test]
    fn refuses_bad_rows() {
        let p = "{name}_rot_xyz_{axis}";
        assert!(
            err(&ROT.replace("0,0,1,2,3,4,5,6", "0,0,1,2,3,4,5"), p)
                .contains("line 2: 7 fields where the header has 8")
        );
        assert!(
            err(&ROT.replace(",7,", ",7a,"), p)
                .contains("line 3, field `wrist_rot_xyz_1`: `7a` is not a number")
        );
        // An ignored column may hold anything.
        assert_eq!(
            read(&ROT.replace("0,0,1", "zero,t0,1"), p).unwrap().frames[0][0],
            Some([1.0, 2.0, 3.0])
        );
    }
}
