//! The manifest of a command's output (`manifest.json` in a fit directory, `PREFIXmanifest.json`
//! beside reconstruct's files): which files one run wrote, their sizes and SHA-256 hashes, the
//! wingfit version and the command. It is written last, so a reader that finds every listed file
//! with its size and hash knows it reads one whole output of one run, and not files of two runs or
//! of an interrupted one.
//!
//! It owns the manifest's JSON and its checks: it reads and hashes the listed files but writes
//! none; the binary's `output` writes the manifest, last.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};

/// One file of the output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// The file's name, relative to the manifest's folder.
    pub name: String,
    /// Its size in bytes.
    pub bytes: u64,
    /// Its SHA-256, lower-case hex.
    pub sha256: String,
}

/// `manifest.json`: one run's output files and where they came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The version of wingfit that wrote the output.
    pub wingfit: String,
    /// The command that wrote it (`run`, `reconstruct`, `overlay`, ...).
    pub command: String,
    /// The main input, as given on the command line (a session file, a capture).
    pub source: String,
    /// Every file the run wrote, except the manifest itself.
    pub files: Vec<Entry>,
}

/// The SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl Entry {
    /// The entry of the file `name` whose contents are `bytes`.
    pub fn of(name: impl Into<String>, bytes: &[u8]) -> Entry {
        Entry {
            name: name.into(),
            bytes: bytes.len() as u64,
            sha256: sha256_hex(bytes),
        }
    }
}

/// A writer that hashes and counts what passes through it, so that a file's entry is known when
/// it has been written, without holding the file in memory or reading it back.
pub struct Hashing<W> {
    inner: W,
    sha: Sha256,
    bytes: u64,
}

impl<W: std::io::Write> Hashing<W> {
    /// Hashes what is written to `inner`.
    pub fn new(inner: W) -> Self {
        Hashing {
            inner,
            sha: Sha256::new(),
            bytes: 0,
        }
    }

    /// The writer back, and the entry of the file `name` that it was given.
    pub fn finish(self, name: impl Into<String>) -> (W, Entry) {
        let entry = Entry {
            name: name.into(),
            bytes: self.bytes,
            sha256: self
                .sha
                .finalize()
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect(),
        };
        (self.inner, entry)
    }
}

impl<W: std::io::Write> std::io::Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.sha.update(&buf[..n]);
        self.bytes += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl Manifest {
    /// The manifest as pretty-printed JSON, ending in a newline.
    pub fn to_json(&self) -> String {
        // A manifest is plain strings and integers: it always serialises.
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }

    /// Reads a manifest. Err when it is not one, or lists a name outside its folder (more than
    /// one folder deep, absolute, or with `..`).
    pub fn read(path: &Path) -> Result<Manifest> {
        let text = super::read_text(path)?;
        let m: Manifest = serde_json::from_str(&text).map_err(|e| {
            Error::parse(
                path,
                Some(e.line()),
                None,
                format!("not a wingfit manifest: {e}"),
            )
        })?;
        if let Some(bad) = m.files.iter().find(|f| !is_plain_name(&f.name)) {
            return Err(Error::parse(
                path,
                None,
                Some("files"),
                format!("`{}` is not a file name in the manifest's folder", bad.name),
            ));
        }
        Ok(m)
    }

    /// Every listed file in `dir`, checked against its size and hash; the first that differs is
    /// an error naming it.
    pub fn verify(&self, path: &Path, dir: &Path) -> Result<()> {
        self.verify_hashing(path, dir, |_| true)
    }

    /// Every listed file checked for its size, and those `hash` picks for their hash too: a
    /// reader hashes what it reads, not the other files of the output (a fit's 12 MB usda).
    pub fn verify_hashing(
        &self,
        path: &Path,
        dir: &Path,
        hash: impl Fn(&str) -> bool,
    ) -> Result<()> {
        for f in &self.files {
            let p = dir.join(&f.name);
            let broken = |what: String| {
                Error::invalid(format!(
                    "{}: {what}, so it is not the output that {} describes (an interrupted or mixed write?); rerun the command that made it",
                    p.display(),
                    path.display()
                ))
            };
            if !hash(&f.name) {
                let len = std::fs::metadata(&p)
                    .map_err(|e| broken(format!("cannot be read ({e})")))?
                    .len();
                if len != f.bytes {
                    return Err(broken(format!(
                        "holds {len} bytes where the manifest lists {}",
                        f.bytes
                    )));
                }
                continue;
            }
            let bytes = std::fs::read(&p).map_err(|e| broken(format!("cannot be read ({e})")))?;
            if bytes.len() as u64 != f.bytes {
                return Err(broken(format!(
                    "holds {} bytes where the manifest lists {}",
                    bytes.len(),
                    f.bytes
                )));
            }
            if sha256_hex(&bytes) != f.sha256 {
                return Err(broken("differs from its hash in the manifest".into()));
            }
        }
        Ok(())
    }

    /// The listed files' names, in the manifest's order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.files.iter().map(|f| f.name.as_str())
    }
}

/// A name that stays in the manifest's folder (or one folder below it, as a rig's meshes do).
fn is_plain_name(name: &str) -> bool {
    let p = Path::new(name);
    !name.is_empty()
        && p.components()
            .all(|c| matches!(c, std::path::Component::Normal(_)))
}

/// The manifest of a fit directory.
pub const FIT_MANIFEST: &str = "manifest.json";

/// Checks a fit directory against its manifest before anything reads it: every file's size, and
/// the hash of those `hash` picks.
pub fn verify_fit_dir(dir: &Path, hash: impl Fn(&str) -> bool) -> Result<Manifest> {
    let path: PathBuf = dir.join(FIT_MANIFEST);
    if !path.is_file() {
        return Err(Error::invalid(format!(
            "{}: no {FIT_MANIFEST}, so it is not a whole fit directory (an interrupted `wingfit run`, or one from before wingfit 0.1 wrote manifests); rerun `wingfit run SESSION --out {}`",
            dir.display(),
            dir.display()
        )));
    }
    let m = Manifest::read(&path)?;
    m.verify_hashing(&path, dir, hash)?;
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_changed_or_missing_file_is_named() {
        let dir = std::env::temp_dir().join(format!("wingfit-manifest-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("a.csv"), b"1,2\n").unwrap();
        let m = Manifest {
            wingfit: "0".into(),
            command: "test".into(),
            source: "x".into(),
            files: vec![Entry::of("a.csv", b"1,2\n")],
        };
        std::fs::write(dir.join(FIT_MANIFEST), m.to_json()).unwrap();
        assert_eq!(verify_fit_dir(&dir, |_| true).unwrap(), m);
        std::fs::write(dir.join("a.csv"), b"1,3\n").unwrap();
        let e = verify_fit_dir(&dir, |_| true).unwrap_err().to_string();
        assert!(e.contains("a.csv") && e.contains("hash"), "{e}");
        std::fs::remove_file(dir.join("a.csv")).unwrap();
        let e = verify_fit_dir(&dir, |_| true).unwrap_err().to_string();
        assert!(e.contains("a.csv") && e.contains("cannot be read"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
        let mut h = Hashing::new(Vec::new());
        std::io::Write::write_all(&mut h, b"1,2\n").unwrap();
        assert_eq!(h.finish("a.csv").1, Entry::of("a.csv", b"1,2\n"));
        assert!(
            !is_plain_name("../x") && !is_plain_name("/etc/passwd") && is_plain_name("m/a.obj")
        );
    }
}
