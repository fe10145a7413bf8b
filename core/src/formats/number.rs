//! Numbers in CSV text at disk speed: a cell parsed without allocating, a float written as the
//! same text as Rust's `{}` (the shortest that reads back bit for bit), and rows of a large file
//! rendered in parallel. Every CSV reader and writer of `formats` goes through here, so that the
//! text wingfit writes does not depend on which file it is in.

use std::io::Write;

use rayon::prelude::*;

/// `v` as CSV text: `NaN` as DLTdv writes it, otherwise exactly what `format!("{v}")` gives.
pub(crate) fn num(v: f64) -> String {
    let mut out = Vec::with_capacity(24);
    push_num(&mut out, v);
    // push_num writes only ASCII.
    String::from_utf8(out).unwrap_or_default()
}

/// Appends `num(v)` to `out`.
///
/// zmij finds the same digits as std's Display (the shortest that read back to `v`, and of those
/// the closest to it) several times faster, but spells some of them differently: `1.0` for `1`,
/// and an exponent (`1e-7`) where Display writes every digit. The first is trimmed; the second
/// falls back to Display. The two also break a tie differently, when `v` lies exactly halfway
/// between two shortest strings (-1691902596416528.25: zmij and Ryū `.2`, Display `.3`), so a
/// value that can be such a tie goes to Display too (`may_tie`). The text is then byte for byte
/// what `{}` writes (tested below on random bits).
#[inline]
pub(crate) fn push_num(out: &mut Vec<u8>, v: f64) {
    if v.is_nan() {
        out.extend_from_slice(b"NaN");
        return;
    }
    if !v.is_finite() || may_tie(v) {
        return push_display(out, v);
    }
    let mut buf = zmij::Buffer::new();
    let s = buf.format_finite(v).as_bytes();
    // `1.0` is an integer; an exponent ends in digits, so never in `.0`.
    if let Some(int) = s.strip_suffix(b".0") {
        return out.extend_from_slice(int);
    }
    // An exponent is `e`, a sign and at most three digits, so its `e` is among the last five
    // bytes: five compares rather than a scan of every digit.
    if s[s.len().saturating_sub(5)..].contains(&b'e') {
        return push_display(out, v);
    }
    out.extend_from_slice(s);
}

/// `v` as Display writes it: kept out of line, so that the formatter's code does not crowd the
/// common path (with the `.0` test first, 36 to 31 ns a number, zmij's own share being 27).
#[cold]
#[inline(never)]
fn push_display(out: &mut Vec<u8>, v: f64) {
    let _ = write!(out, "{v}");
}

/// False when `v` cannot lie halfway between two shortest decimal strings. A tie needs the
/// exact decimal value of `v` to have one digit more than the shortest string, so at most 18
/// significant digits; a double with k binary digits after the point has k decimal ones, of
/// which at most 0.302 k + 1 are leading zeros, so its exact value has more than 18 significant
/// digits when k > 27. Measured values (a pixel coordinate with noise, a position in metres) use
/// every bit of the mantissa, k >= 40; an integer (k = 0) is written exactly, with no tie.
#[inline]
fn may_tie(v: f64) -> bool {
    let bits = v.to_bits();
    let exp = ((bits >> 52) & 0x7ff) as i64;
    let mantissa = bits & ((1 << 52) - 1);
    let (m, e) = if exp == 0 {
        (mantissa, -1074)
    } else {
        (mantissa | (1 << 52), exp - 1075)
    };
    if m == 0 {
        return false;
    }
    let k = -(e + i64::from(m.trailing_zeros()));
    (1..=27).contains(&k)
}

/// A trimmed cell's value: NaN for an empty or `NaN` (any case) cell, None when it is not a
/// number. Values are what `str::parse::<f64>` gives: both parsers round correctly, and a cell
/// fast-float2 refuses is handed to std, so that what reads as a number is unchanged.
#[inline]
pub(crate) fn cell_value(cell: &[u8]) -> Option<f64> {
    if cell.is_empty() || cell.eq_ignore_ascii_case(b"nan") {
        return Some(f64::NAN);
    }
    match fast_float2::parse::<f64, _>(cell) {
        Ok(v) => Some(v),
        Err(_) => std::str::from_utf8(cell).ok()?.parse().ok(),
    }
}

/// Rows below this are rendered on the calling thread: a thread pool costs more than they do.
const PARALLEL_ROWS: usize = 256;
/// About how much text one task renders: enough that a task costs far more than handing it to
/// a thread, little enough that a round of them stays in the cache until it is written.
const TASK_BYTES: usize = 128 << 10;
/// Tasks per round, per thread.
const TASKS_PER_THREAD: usize = 2;

/// Writes `n_rows` rows, each rendered by `row` into an empty buffer (its text and newline), in
/// row order; rows are rendered in parallel for a large table.
pub(crate) fn write_rows<W: Write + Send>(
    w: &mut W,
    n_rows: usize,
    row: impl Fn(usize, &mut Vec<u8>) + Sync,
) -> std::io::Result<()> {
    if n_rows < PARALLEL_ROWS {
        let mut buf = Vec::new();
        for r in 0..n_rows {
            buf.clear();
            row(r, &mut buf);
            w.write_all(&buf)?;
        }
        return Ok(());
    }
    // The first row's length sizes the tasks, whether a row is 20 bytes or 20 KB.
    let mut first = Vec::new();
    row(0, &mut first);
    w.write_all(&first)?;
    let row_bytes = first.len().max(1);
    let rows_per_task = (TASK_BYTES / row_bytes).clamp(1, 4096);
    let per_round = rows_per_task * TASKS_PER_THREAD * rayon::current_num_threads().max(1);
    // Each task renders into a buffer kept from the round before last, so that after the first
    // two rounds no buffer grows, and no page is faulted in or handed back to the system again.
    let render = |round: usize, bufs: &mut Vec<Vec<u8>>| {
        let end = (round + per_round).min(n_rows);
        bufs.resize_with((end - round).div_ceil(rows_per_task), || {
            // Room for rows a little longer than the first.
            Vec::with_capacity(rows_per_task * row_bytes * 5 / 4)
        });
        bufs.par_iter_mut().enumerate().for_each(|(task, buf)| {
            buf.clear();
            let start = round + task * rows_per_task;
            for r in start..(start + rows_per_task).min(end) {
                row(r, buf);
            }
        });
    };
    let write = |w: &mut W, bufs: &[Vec<u8>]| bufs.iter().try_for_each(|b| w.write_all(b));
    // A round is written (and hashed, by an output's writer) while the next one renders.
    let mut pending = Vec::new();
    let mut next = Vec::new();
    for round in (1..n_rows).step_by(per_round) {
        let (written, ()) = rayon::join(|| write(w, &pending), || render(round, &mut next));
        written?;
        std::mem::swap(&mut pending, &mut next);
    }
    write(w, &pending)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn numbers_are_written_as_display_writes_them() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(14);
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1e-7,
            1e-5,
            1e15,
            1e16,
            1e17,
            1e21,
            1e22,
            123456789012345680.0,
            // Exactly representable (a multiple of its ulp, 0.25), and a tie for the shortest
            // digits: written out whole on purpose.
            #[allow(clippy::excessive_precision)]
            -1691902596416528.25,
            0.3,
            2.5,
            640.125,
            1e-300,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
            5e-324,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        let random = (0..2_000_000).map(|k| match k % 5 {
            // Any bit pattern, so every exponent is tried.
            0 => f64::from_bits(rng.r#gen::<u64>()),
            // Pixel coordinates and metres, as the captures hold them.
            1 => rng.gen_range(-2000.0..2000.0),
            2 => rng.gen_range(-1.0..1.0) * 10f64.powi(rng.gen_range(-12..12)),
            3 => rng.gen_range(-1e6f64..1e6).round() / 1e3,
            // Few bits after the point: where ties can be.
            _ => f64::from_bits(rng.r#gen::<u64>() & !((1 << rng.gen_range(0..52)) - 1)),
        });
        for v in special.into_iter().chain(random) {
            let want = if v.is_nan() {
                "NaN".to_owned()
            } else {
                format!("{v}")
            };
            assert_eq!(num(v), want, "bits {:#x}", v.to_bits());
        }
    }

    #[test]
    fn cells_parse_as_std_parses_them() {
        for cell in [
            "1",
            "-1.5",
            "+2",
            ".5",
            "5.",
            "1e3",
            "1E-3",
            "-0",
            "1e400",
            "inf",
            "-Infinity",
            "0x10",
            "1,5",
            "1.2.3",
            "e5",
            "+",
            "-",
            "1e",
            "١",
            "12abc",
        ] {
            let std = cell.parse::<f64>().ok();
            let got = cell_value(cell.as_bytes());
            assert_eq!(
                got.map(f64::to_bits),
                std.map(f64::to_bits),
                "cell `{cell}`"
            );
        }
        assert!(cell_value(b"").is_some_and(f64::is_nan));
        assert!(cell_value(b"nAn").is_some_and(f64::is_nan));
    }

    #[test]
    fn rows_come_out_in_order() {
        for n in [0, 1, 255, 256, 5000] {
            let mut par = Vec::new();
            write_rows(&mut par, n, |r, b| {
                let _ = writeln!(b, "{r}");
            })
            .unwrap();
            let want: String = (0..n).map(|r| format!("{r}\n")).collect();
            assert_eq!(String::from_utf8(par).unwrap(), want);
        }
        // Rows of a kilobyte and more, some longer than the first: many rounds, with the
        // buffers of one round reused two rounds later.
        let row = |r: usize| format!("{r:>w$}\n", w = 1000 + r % 300);
        let mut par = Vec::new();
        write_rows(&mut par, 5000, |r, b| {
            b.extend_from_slice(row(r).as_bytes())
        })
        .unwrap();
        let want: String = (0..5000).map(row).collect();
        assert!(par == want.as_bytes());
    }
}
