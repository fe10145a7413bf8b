//! Output files are written to temporary files beside their targets as they are made, and only
//! renamed into place once every one of them was written: an error never leaves a half-written or
//! partial set of outputs behind. Dropped without a commit, an `Outputs` removes its temporary
//! files and the folders it made for them.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use tempfile::NamedTempFile;

/// One output written to its temporary file, waiting to be renamed into place.
pub struct Staged {
    tmp: NamedTempFile,
    path: PathBuf,
}

/// Writes `bytes` to a temporary file in `path`'s folder, which must exist (`Outputs::make_dir`).
pub fn stage(path: PathBuf, bytes: &[u8]) -> Result<Staged> {
    let dir = folder_of(&path);
    let mut tmp = NamedTempFile::new_in(&dir)
        .with_context(|| format!("creating a temporary file in {}", dir.display()))?;
    tmp.write_all(bytes)
        .and_then(|_| tmp.flush())
        .with_context(|| format!("writing {}", path.display()))?;
    // Temporary files are private (0600); an output is an ordinary file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o644))
            .with_context(|| format!("setting the permissions of {}", path.display()))?;
    }
    Ok(Staged { tmp, path })
}

fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Removes `dir` and the folders under it, unless they hold a file.
fn remove_empty_tree(dir: &Path) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.path().is_dir() {
                remove_empty_tree(&e.path());
            }
        }
    }
    let _ = std::fs::remove_dir(dir);
}

#[derive(Default)]
pub struct Outputs {
    files: Vec<Staged>,
    /// The outermost folders made for the outputs, removed again if nothing lands in them.
    made: Vec<PathBuf>,
}

impl Outputs {
    /// Makes a folder for outputs (and its parents), remembering what did not exist before.
    pub fn make_dir(&mut self, dir: &Path) -> Result<()> {
        if let Some(top) = dir
            .ancestors()
            .take_while(|d| !d.as_os_str().is_empty() && !d.exists())
            .last()
        {
            self.made.push(top.to_path_buf());
        }
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the folder {}", dir.display()))
    }

    /// Renders one file with `f` and stages it.
    pub fn add(
        &mut self,
        path: impl Into<PathBuf>,
        f: impl FnOnce(&mut Vec<u8>) -> std::io::Result<()>,
    ) -> Result<()> {
        let path = path.into();
        let mut buf = Vec::new();
        f(&mut buf).with_context(|| format!("rendering {}", path.display()))?;
        self.make_dir(&folder_of(&path))?;
        self.files.push(stage(path, &buf)?);
        Ok(())
    }

    /// Takes a file staged elsewhere (by a worker thread, in a folder made by `make_dir`).
    pub fn push(&mut self, s: Staged) {
        self.files.push(s);
    }

    pub fn paths(&self) -> impl Iterator<Item = &Path> {
        self.files.iter().map(|s| s.path.as_path())
    }

    /// Renames every staged file into place.
    pub fn commit(mut self) -> Result<()> {
        self.made.clear();
        for s in std::mem::take(&mut self.files) {
            s.tmp
                .persist(&s.path)
                .with_context(|| format!("moving the output into place at {}", s.path.display()))?;
        }
        Ok(())
    }
}

impl Drop for Outputs {
    fn drop(&mut self) {
        self.files.clear();
        for d in self.made.iter().rev() {
            remove_empty_tree(d);
        }
    }
}
