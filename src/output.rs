//! Output files are written to temporary files beside their targets as they are made, and only
//! renamed into place once every one of them was written: an error never leaves a half-written or
//! partial set of outputs behind. Dropped without a commit, an `Outputs` removes its temporary
//! files and the folders it made for them.
//!
//! An output never replaces one of the command's own inputs (`Outputs::reading`), nor anything
//! that is not a regular file: a symbolic link, a device, a FIFO or a folder at an output's path
//! is refused, as is a read-only file, before anything is written.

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
    /// The command's inputs, as canonical paths: no output may land on one.
    inputs: Vec<PathBuf>,
    /// Files of an earlier run to remove on commit.
    stale: Vec<PathBuf>,
}

/// The canonical path an output would have: its folder's canonical path and its name (the output
/// itself need not exist).
fn canonical_target(path: &Path) -> Option<PathBuf> {
    let dir = std::fs::canonicalize(folder_of(path)).ok()?;
    Some(dir.join(path.file_name()?))
}

impl Outputs {
    /// Outputs for a command that reads `inputs` (files that do not exist are passed over).
    pub fn reading<'a>(inputs: impl IntoIterator<Item = &'a Path>) -> Outputs {
        Outputs {
            files: Vec::new(),
            made: Vec::new(),
            stale: Vec::new(),
            inputs: inputs
                .into_iter()
                .filter_map(|p| std::fs::canonicalize(p).ok())
                .collect(),
        }
    }

    /// Refuses an output path that is an input, or holds what an output must not replace.
    pub fn check(&self, path: &Path) -> Result<()> {
        if let Some(target) = canonical_target(path)
            && self.inputs.contains(&target)
        {
            anyhow::bail!(
                "{}: this output would replace one of the command's own inputs; write it elsewhere",
                path.display()
            );
        }
        let Ok(meta) = std::fs::symlink_metadata(path) else {
            return Ok(());
        };
        let kind = meta.file_type();
        if kind.is_symlink() {
            anyhow::bail!(
                "{}: is a symbolic link, which wingfit does not replace; give the path it points to",
                path.display()
            );
        }
        if !kind.is_file() {
            let what = if kind.is_dir() {
                "a folder"
            } else {
                "not a regular file (a device, FIFO or socket)"
            };
            anyhow::bail!(
                "{}: is {what}, which an output does not replace",
                path.display()
            );
        }
        if meta.permissions().readonly() {
            anyhow::bail!(
                "{}: is read-only; wingfit does not replace it (make it writable, or write elsewhere)",
                path.display()
            );
        }
        Ok(())
    }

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
        self.check(&path)?;
        let mut buf = Vec::new();
        f(&mut buf).with_context(|| format!("rendering {}", path.display()))?;
        self.make_dir(&folder_of(&path))?;
        self.files.push(stage(path, &buf)?);
        Ok(())
    }

    /// Takes a file staged elsewhere (by a worker thread, in a folder made by `make_dir`).
    pub fn push(&mut self, s: Staged) -> Result<()> {
        self.check(&s.path)?;
        self.files.push(s);
        Ok(())
    }

    pub fn paths(&self) -> impl Iterator<Item = &Path> {
        self.files.iter().map(|s| s.path.as_path())
    }

    /// A file an earlier run wrote here that this one does not: removed when the outputs are
    /// committed, so that it cannot pass for part of this run's output. Never an input.
    pub fn stale(&mut self, path: impl Into<PathBuf>) {
        self.stale.push(path.into());
    }

    /// Renames every staged file into place, then removes the stale ones.
    pub fn commit(mut self) -> Result<()> {
        self.made.clear();
        for s in std::mem::take(&mut self.files) {
            s.tmp
                .persist(&s.path)
                .with_context(|| format!("moving the output into place at {}", s.path.display()))?;
        }
        for p in std::mem::take(&mut self.stale) {
            let is_input = canonical_target(&p).is_some_and(|t| self.inputs.contains(&t));
            let is_file = std::fs::symlink_metadata(&p).is_ok_and(|m| m.file_type().is_file());
            if is_file && !is_input {
                std::fs::remove_file(&p)
                    .with_context(|| format!("removing the stale {}", p.display()))?;
            }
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

/// A claim on an output while a command writes it: `.NAME.wingfit-lock` beside the output,
/// holding the writer's process id, removed when the claim is dropped. A second writer is refused
/// with the holder's id; a claim whose process is gone (killed, say) is taken over.
pub struct OutputLock {
    path: Option<PathBuf>,
}

impl OutputLock {
    pub fn take(out: &Path) -> Result<OutputLock> {
        let parent = folder_of(out);
        let Some(name) = out.file_name() else {
            return Ok(OutputLock { path: None });
        };
        // An output whose folder does not exist yet has no writer to meet: none is made here, so
        // that a refused command leaves no folder behind.
        if !parent.is_dir() {
            return Ok(OutputLock { path: None });
        }
        let path = parent.join(format!(".{}.wingfit-lock", name.to_string_lossy()));
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    writeln!(f, "{}", std::process::id())
                        .with_context(|| format!("writing {}", path.display()))?;
                    return Ok(OutputLock { path: Some(path) });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(&path).unwrap_or_default();
                    let pid = holder.trim().parse::<u32>().ok();
                    if let Some(pid) = pid
                        && alive(pid)
                    {
                        anyhow::bail!(
                            "{}: another wingfit (process {pid}) is writing it; wait for it, or remove {} if that process is not wingfit",
                            out.display(),
                            path.display()
                        );
                    }
                    // Its writer is gone: the claim is stale.
                    let _ = std::fs::remove_file(&path);
                }
                Err(e) => {
                    return Err(e).with_context(|| format!("creating {}", path.display()));
                }
            }
        }
        anyhow::bail!("{}: could not claim it ({})", out.display(), path.display())
    }
}

/// Whether a process runs: Linux's /proc, elsewhere assumed so (a stale claim is then removed by
/// hand, as the message says).
fn alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        true
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        if let Some(p) = &self.path {
            let _ = std::fs::remove_file(p);
        }
    }
}
