//! Damaged input never panics, hangs or allocates wildly: 20,000 mutations and truncations of
//! the sample files, each read must return (Ok or Err).

use super::common;
use wingfit_core::formats::c3d::Processor;

/// xorshift64*: a fixed-seed generator, so a failure can be replayed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// The file cut to its first `keep` frames, the header's last frame patched to match, so that
/// 20,000 reads stay quick in a debug build (the structure to break is in the first blocks).
fn shortened(file: &[u8], keep: usize) -> Vec<u8> {
    let Ok(full) = wingfit_core::formats::c3d::read(file) else {
        return file.to_vec();
    };
    let n = full.frames.len();
    if n <= keep {
        return file.to_vec();
    }
    // The shortest prefix that still reads ends after frame n: it gives the frame size.
    let (mut lo, mut hi) = (512, file.len());
    while lo < hi {
        let mid = (lo + hi) / 2;
        if wingfit_core::formats::c3d::read(&file[..mid]).is_ok() {
            hi = mid
        } else {
            lo = mid + 1
        }
    }
    let word = |at: usize| match full.processor {
        Processor::Mips => u16::from_be_bytes([file[at], file[at + 1]]),
        _ => u16::from_le_bytes([file[at], file[at + 1]]),
    };
    let data_at = (usize::from(word(16)) - 1) * 512;
    let frame_bytes = (hi - data_at) / n;
    let mut out = file[..data_at + keep * frame_bytes].to_vec();
    let last = word(6) + keep as u16 - 1;
    let last = if full.processor == Processor::Mips {
        last.to_be_bytes()
    } else {
        last.to_le_bytes()
    };
    out[8..10].copy_from_slice(&last);
    assert_eq!(
        wingfit_core::formats::c3d::read(&out).map(|c| c.frames.len()),
        Ok(keep)
    );
    out
}

#[test]
fn twenty_thousand_mutations_never_panic() {
    let Some(data) = common::Data::find() else {
        return;
    };
    let names = [
        "Eb015pi.c3d",
        "Eb015vr.c3d",
        "Eb015si.c3d",
        "Dance.c3d",
        "MyCube.c3d",
        "shd01.c3d",
        "DEC_INT.C3D",
        "pc_real.c3d",
        "BKINtechnologies.c3d",
        "bad_parameter_section.c3d",
    ];
    let files: Vec<Vec<u8>> = names
        .iter()
        .map(|n| shortened(&data.bytes(n), 12))
        .collect();
    // C3D_FUZZ_ITERATIONS and C3D_FUZZ_SEED run longer or other campaigns by hand.
    let env = |name: &str, default: u64| {
        std::env::var(name)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let mut rng = Rng(env("C3D_FUZZ_SEED", 0x9e37_79b9_7f4a_7c15) | 1);
    let (mut ok, mut refused) = (0, 0);
    for i in 0..env("C3D_FUZZ_ITERATIONS", 20_000) as usize {
        let mut file = files[i % files.len()].clone();
        // Mostly aim at the header and parameter section, where counts and offsets live.
        let hot = |rng: &mut Rng, len: usize| {
            if rng.below(4) == 0 {
                rng.below(len)
            } else {
                rng.below(len.min(4096))
            }
        };
        match rng.below(5) {
            0 => file.truncate(rng.below(file.len() + 1)),
            1 => {
                for _ in 0..1 + rng.below(8) {
                    let at = hot(&mut rng, file.len());
                    file[at] = rng.next() as u8;
                }
            }
            2 => {
                // Extreme 16-bit values (counts, offsets, block numbers).
                let at = hot(&mut rng, file.len() - 1);
                let v = [0u16, 1, 0x7fff, 0x8000, 0xffff][rng.below(5)];
                file[at..at + 2].copy_from_slice(&v.to_le_bytes());
            }
            3 => {
                let at = hot(&mut rng, file.len());
                let bit = rng.below(8);
                file[at] ^= 1 << bit;
                file.truncate(at + rng.below(file.len() - at + 1));
            }
            _ => {
                // Copy a run of bytes over another place: plausible-looking garbage.
                let (from, to, len) = (
                    hot(&mut rng, file.len()),
                    hot(&mut rng, file.len()),
                    1 + rng.below(64),
                );
                let run: Vec<u8> = file[from..(from + len).min(file.len())].to_vec();
                let end = (to + run.len()).min(file.len());
                file[to..end].copy_from_slice(&run[..end - to]);
            }
        }
        match wingfit_core::formats::c3d::read(&file) {
            Ok(c3d) => {
                ok += 1;
                // Whatever was read can be written and read again (checked now and then: slow).
                if ok % 16 == 0 {
                    wingfit_core::formats::c3d::read(&wingfit_core::formats::c3d::write(&c3d))
                        .expect("our own output reads");
                }
            }
            Err(e) => {
                refused += 1;
                assert!(!e.to_string().is_empty());
            }
        }
    }
    eprintln!("{ok} read, {refused} refused");
    assert!(ok > 1000 && refused > 1000, "{ok} read, {refused} refused");
}
