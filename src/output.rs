//! How a command's outputs become visible: whole or not at all, never over an input.
//!
//! - A single file (`calibrate`, `export`) is written to a temporary file beside its target and
//!   renamed into place.
//! - A folder (`run`, `overlay`, `synth`) is built in a hidden sibling (`.NAME.wingfit-new-PID`)
//!   with its manifest written last, and swapped with the earlier folder in one atomic exchange
//!   (Linux's renameat2 RENAME_EXCHANGE); the earlier folder is then removed. Nothing of an
//!   earlier run survives into a later one, so a folder is replaced only when it is empty or every
//!   entry in it is one its manifest lists: a folder of the user's own files is refused.
//! - Files beside others under a prefix (`reconstruct`, `fill`) are staged as hidden temporary
//!   files and renamed into place by a journal (`claim::Journal`) that the next writer completes
//!   if this one dies between two renames; `PREFIXCOMMAND-manifest.json` goes last and lists
//!   them (one per command, so that `fill` and `reconstruct` sharing a prefix keep each other's
//!   files).
//!
//! Every output is claimed while written (`claim::Claim`). An output never replaces one of the
//! command's inputs, nor a symbolic link, device, FIFO, folder or read-only file.
//!
//! It owns how files are made, never what they hold: the bytes come from the commands, the
//! manifest's format from wingfit-core's `manifest`, the claims and journals from `claim`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use std::io::Write as _;

use wingfit_core::formats::manifest::{Entry, FIT_MANIFEST, Hashing, Manifest};

use crate::claim::{self, Claim, Journal, folder_of, temp_name};

/// What an output is rendered into: its file, buffered, hashed on the way.
pub type Sink = Hashing<std::io::BufWriter<std::fs::File>>;

/// Writes `file` as `f` renders it, flushed, and gives its manifest entry under `name`.
fn stream(
    file: std::fs::File,
    name: &str,
    f: impl FnOnce(&mut Sink) -> std::io::Result<()>,
) -> std::io::Result<Entry> {
    // Small: the large tables arrive in parts of many rows, which a buffer no larger than them
    // passes straight to the file instead of copying; it gathers only the small writes.
    let mut w = Hashing::new(std::io::BufWriter::with_capacity(64 << 10, file));
    f(&mut w)?;
    let (buffered, entry) = w.finish(name);
    buffered.into_inner().map_err(|e| e.into_error())?;
    Ok(entry)
}

/// One output written, waiting to be made visible.
pub struct Staged {
    /// Where it will be.
    path: PathBuf,
    /// A temporary file beside `path` (files) or nothing (a folder's files are written in the
    /// staging folder under their own names).
    tmp: Option<tempfile::TempPath>,
    entry: Entry,
}

enum Mode {
    /// Each file renamed into place on its own.
    Files,
    /// Files sharing a prefix, with a manifest: (folder, manifest file name).
    Prefix { folder: PathBuf, manifest: String },
    /// A folder replaced whole: (the folder, its staging sibling).
    Folder { out: PathBuf, staging: PathBuf },
}

pub struct Outputs {
    mode: Mode,
    files: Vec<Staged>,
    /// The outermost folders made for the outputs, removed again if nothing lands in them.
    made: Vec<PathBuf>,
    /// The command's inputs, as canonical paths: no output may land on one.
    inputs: Vec<PathBuf>,
    /// Files of an earlier run to remove on commit (prefix outputs).
    stale: Vec<PathBuf>,
    /// For the manifest: the command and its main input.
    command: String,
    source: String,
    _claim: Option<Claim>,
}

/// The canonical path an output would have: its folder's canonical path and its name (the output
/// itself need not exist).
fn canonical_target(path: &Path) -> Option<PathBuf> {
    let dir = std::fs::canonicalize(folder_of(path)).ok()?;
    Some(dir.join(path.file_name()?))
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

/// Refuses to replace what is not a regular, writable file.
fn replaceable_file(path: &Path) -> Result<()> {
    let Ok(meta) = std::fs::symlink_metadata(path) else {
        return Ok(());
    };
    let kind = meta.file_type();
    if kind.is_symlink() {
        bail!(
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
        bail!(
            "{}: is {what}, which an output does not replace",
            path.display()
        );
    }
    if meta.permissions().readonly() {
        bail!(
            "{}: is read-only; wingfit does not replace it (make it writable, or write elsewhere)",
            path.display()
        );
    }
    Ok(())
}

/// Refuses an output folder that holds what no manifest of an earlier run lists.
fn replaceable_folder(out: &Path) -> Result<()> {
    let meta = match std::fs::symlink_metadata(out) {
        Ok(m) => m,
        Err(_) => return Ok(()),
    };
    if meta.file_type().is_symlink() {
        bail!(
            "{}: is a symbolic link, which wingfit does not replace; give the folder it points to",
            out.display()
        );
    }
    if !meta.is_dir() {
        bail!(
            "{}: is not a folder; this command writes a folder there",
            out.display()
        );
    }
    if meta.permissions().readonly() {
        bail!(
            "{}: is read-only; wingfit does not replace it",
            out.display()
        );
    }
    let manifest_path = out.join(FIT_MANIFEST);
    let listed: Vec<String> = if manifest_path.is_file() {
        Manifest::read(&manifest_path)?
            .names()
            .map(str::to_owned)
            .collect()
    } else {
        Vec::new()
    };
    // A listed file's folders are the run's too.
    let mut known: std::collections::BTreeSet<PathBuf> = [PathBuf::from(FIT_MANIFEST)].into();
    for n in &listed {
        for a in Path::new(n)
            .ancestors()
            .filter(|a| !a.as_os_str().is_empty())
        {
            known.insert(a.to_path_buf());
        }
    }
    let mut foreign = Vec::new();
    let mut walk = vec![PathBuf::new()];
    while let Some(rel) = walk.pop() {
        let entries = std::fs::read_dir(out.join(&rel))
            .with_context(|| format!("reading the folder {}", out.join(&rel).display()))?;
        for e in entries.flatten() {
            let r = rel.join(e.file_name());
            if !known.contains(&r) {
                foreign.push(r.display().to_string());
            } else if e.file_type().is_ok_and(|t| t.is_dir()) {
                walk.push(r);
            }
        }
    }
    if !foreign.is_empty() {
        foreign.sort();
        let more = if foreign.len() > 5 {
            format!(" and {} more", foreign.len() - 5)
        } else {
            String::new()
        };
        foreign.truncate(5);
        bail!(
            "{}: holds {}{more}, which no wingfit manifest there lists; wingfit replaces an output folder whole, so give a new or empty folder",
            out.display(),
            foreign.join(", ")
        );
    }
    Ok(())
}

/// The folder and name part of a prefix (`runs/r07_` is `runs` and `r07_`; `runs/` is `runs`
/// and ``).
pub fn split_prefix(prefix: &str) -> (PathBuf, String) {
    match prefix.rfind(['/', std::path::MAIN_SEPARATOR]) {
        Some(i) => (
            PathBuf::from(if i == 0 { "/" } else { &prefix[..i] }),
            prefix[i + 1..].to_owned(),
        ),
        None => (PathBuf::from("."), prefix.to_owned()),
    }
}

/// The manifest of `command`'s files under a prefix's name part.
pub fn prefix_manifest(name: &str, command: &str) -> String {
    format!("{name}{command}-manifest.json")
}

impl Outputs {
    fn new(mode: Mode) -> Outputs {
        Outputs {
            mode,
            files: Vec::new(),
            made: Vec::new(),
            inputs: Vec::new(),
            stale: Vec::new(),
            command: String::new(),
            source: String::new(),
            _claim: None,
        }
    }

    /// Single files, each renamed into place, for a command that reads `inputs` (files that do
    /// not exist are passed over).
    pub fn reading<'a>(inputs: impl IntoIterator<Item = &'a Path>) -> Outputs {
        let mut o = Outputs::new(Mode::Files);
        o.add_inputs(inputs);
        o
    }

    fn add_inputs<'a>(&mut self, inputs: impl IntoIterator<Item = &'a Path>) {
        self.inputs.extend(
            inputs
                .into_iter()
                .filter_map(|p| std::fs::canonicalize(p).ok()),
        );
    }

    /// Files sharing `prefix`, listed in `PREFIXCOMMAND-manifest.json`, claimed from now until
    /// commit. Files the same command's earlier manifest lists that this run does not write are
    /// removed.
    pub fn prefix(prefix: &str, command: &str, source: &Path) -> Result<Outputs> {
        let (folder, name) = split_prefix(prefix);
        let manifest = prefix_manifest(&name, command);
        let mp = folder.join(&manifest);
        replaceable_file(&mp)?;
        let mut o = Outputs::new(Mode::Prefix {
            folder: folder.clone(),
            manifest,
        });
        // The folder is made now (and removed again if nothing lands in it), so that even the
        // first writer into a new folder holds a claim.
        o.make_dir(&folder)?;
        let claim = Claim::take(&folder, &name, prefix)?;
        if mp.is_file()
            && let Ok(m) = Manifest::read(&mp)
        {
            o.stale.extend(m.names().map(|n| folder.join(n)));
        }
        o.command = command.to_owned();
        o.source = source.display().to_string();
        o._claim = Some(claim);
        Ok(o)
    }

    /// A folder built aside and swapped in whole at commit, claimed from now until then.
    pub fn folder(out: &Path, command: &str, source: &Path) -> Result<Outputs> {
        let Some(name) = out.file_name().map(|n| n.to_string_lossy().into_owned()) else {
            bail!(
                "{}: give the output folder a name (not `.`, `..` or `/`)",
                out.display()
            );
        };
        replaceable_folder(out)?;
        let parent = folder_of(out);
        let mut o = Outputs::new(Mode::Files);
        o.make_dir(&parent)?;
        o._claim = Some(Claim::take(&parent, &name, &out.display().to_string())?);
        // Checked again under the claim: another writer may have just finished.
        replaceable_folder(out)?;
        let staging = parent.join(temp_name(&name, "new"));
        std::fs::create_dir(&staging)
            .with_context(|| format!("creating the folder {}", staging.display()))?;
        claim::register(&staging);
        o.mode = Mode::Folder {
            out: out.to_path_buf(),
            staging,
        };
        o.command = command.to_owned();
        o.source = source.display().to_string();
        Ok(o)
    }

    /// Adds the command's inputs; for a folder output, one inside the folder is refused, since
    /// the folder is replaced whole.
    pub fn also_reading<'a>(&mut self, inputs: impl IntoIterator<Item = &'a Path>) -> Result<()> {
        let before = self.inputs.len();
        self.add_inputs(inputs);
        if let Mode::Folder { out, .. } = &self.mode
            && let Ok(o) = std::fs::canonicalize(out)
            && let Some(i) = self.inputs[before..].iter().find(|i| i.starts_with(&o))
        {
            bail!(
                "{}: holds {}, one of the command's inputs, and an output folder is replaced whole; write the output elsewhere",
                out.display(),
                i.display()
            );
        }
        Ok(())
    }

    /// The folder being built, for a command that reads back what it wrote (`run`).
    pub fn staging(&self) -> Option<&Path> {
        match &self.mode {
            Mode::Folder { staging, .. } => Some(staging),
            _ => None,
        }
    }

    /// Refuses an output path that is an input, or holds what an output must not replace.
    fn check(&self, path: &Path) -> Result<()> {
        if let Mode::Folder { out, .. } = &self.mode {
            if path.strip_prefix(out).is_err() {
                bail!(
                    "{}: outside the output folder {}",
                    path.display(),
                    out.display()
                );
            }
            return Ok(());
        }
        if let Some(target) = canonical_target(path)
            && self.inputs.contains(&target)
        {
            bail!(
                "{}: this output would replace one of the command's own inputs; write it elsewhere",
                path.display()
            );
        }
        replaceable_file(path)
    }

    /// Makes a folder (and its parents), remembering what did not exist before.
    fn make_dir(&mut self, dir: &Path) -> Result<()> {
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

    /// Writes one output; it becomes visible at `commit`. Safe to call from worker threads.
    pub fn write(&self, path: PathBuf, bytes: &[u8]) -> Result<Staged> {
        self.write_with(path, |w| w.write_all(bytes))
    }

    /// Writes one output as `f` renders it, hashing as it goes (a 60 MB table is never held
    /// whole); it becomes visible at `commit`. Safe to call from worker threads.
    pub fn write_with(
        &self,
        path: PathBuf,
        f: impl FnOnce(&mut Sink) -> std::io::Result<()>,
    ) -> Result<Staged> {
        self.check(&path)?;
        let writing = || format!("writing {}", path.display());
        let (name, tmp, entry) = match &self.mode {
            Mode::Folder { out, staging } => {
                let rel = path.strip_prefix(out).unwrap_or(&path).to_path_buf();
                let at = staging.join(&rel);
                let dir = folder_of(&at);
                std::fs::create_dir_all(&dir)
                    .with_context(|| format!("creating the folder {}", dir.display()))?;
                let file = std::fs::File::create(&at).with_context(writing)?;
                let name = rel.to_string_lossy().replace('\\', "/");
                let entry = stream(file, &name, f).with_context(writing)?;
                (name, None, entry)
            }
            Mode::Files | Mode::Prefix { .. } => {
                let name = path
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .with_context(|| format!("{}: not a file name", path.display()))?;
                let dir = folder_of(&path);
                let tmp = tempfile::Builder::new()
                    .prefix(&format!("{}-", temp_name(&name, "new")))
                    .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o644))
                    .tempfile_in(&dir)
                    .with_context(|| format!("creating a temporary file in {}", dir.display()))?;
                claim::register(tmp.path());
                let (file, tmp) = tmp.into_parts();
                let entry = stream(file, &name, f).with_context(writing)?;
                (name, Some(tmp), entry)
            }
        };
        // Only a folder or a prefix output has a manifest to list the file in.
        let entry = match self.mode {
            Mode::Files => Entry {
                name,
                bytes: entry.bytes,
                sha256: String::new(),
            },
            _ => entry,
        };
        Ok(Staged { entry, path, tmp })
    }

    /// Renders one file with `f` and writes it: its manifest entry.
    pub fn add(
        &mut self,
        path: impl Into<PathBuf>,
        f: impl FnOnce(&mut Vec<u8>) -> std::io::Result<()>,
    ) -> Result<&Entry> {
        let path = path.into();
        self.check(&path)?;
        let mut buf = Vec::new();
        f(&mut buf).with_context(|| format!("rendering {}", path.display()))?;
        if !matches!(self.mode, Mode::Folder { .. }) {
            self.make_dir(&folder_of(&path))?;
        }
        let s = self.write(path, &buf)?;
        self.files.push(s);
        Ok(&self.files[self.files.len() - 1].entry)
    }

    /// Writes one file as `f` renders it, without holding it in memory (`write_with`): its
    /// manifest entry.
    pub fn add_streamed(
        &mut self,
        path: impl Into<PathBuf>,
        f: impl FnOnce(&mut Sink) -> std::io::Result<()>,
    ) -> Result<&Entry> {
        let path = path.into();
        self.check(&path)?;
        if !matches!(self.mode, Mode::Folder { .. }) {
            self.make_dir(&folder_of(&path))?;
        }
        let s = self.write_with(path, f)?;
        self.files.push(s);
        Ok(&self.files[self.files.len() - 1].entry)
    }

    /// Takes a file written by `write` (from a worker thread, say).
    pub fn push(&mut self, s: Staged) {
        self.files.push(s);
    }

    pub fn paths(&self) -> impl Iterator<Item = &Path> {
        self.files.iter().map(|s| s.path.as_path())
    }

    /// A file an earlier run wrote here that this one does not (and that no manifest lists):
    /// removed at commit, so that it cannot pass for part of this run's output. Never an input.
    pub fn stale(&mut self, path: impl Into<PathBuf>) {
        self.stale.push(path.into());
    }

    fn manifest(&self) -> Manifest {
        let mut files: Vec<Entry> = self.files.iter().map(|s| s.entry.clone()).collect();
        files.sort_by(|a, b| a.name.cmp(&b.name));
        Manifest {
            wingfit: env!("CARGO_PKG_VERSION").to_owned(),
            command: self.command.clone(),
            source: self.source.clone(),
            files,
        }
    }

    /// Makes every output visible at once.
    pub fn commit(mut self) -> Result<()> {
        // The manifest is the last file written.
        let manifest = match &self.mode {
            Mode::Files => None,
            Mode::Prefix { folder, manifest } => Some(folder.join(manifest)),
            Mode::Folder { out, .. } => Some(out.join(FIT_MANIFEST)),
        };
        if let Some(path) = manifest {
            let m = self.write(path, self.manifest().to_json().as_bytes())?;
            self.files.push(m);
        }
        let files = std::mem::take(&mut self.files);
        match std::mem::replace(&mut self.mode, Mode::Files) {
            Mode::Files => {
                let mut guard = claim::pending();
                self.made.clear();
                for s in files {
                    if let Some(tmp) = s.tmp {
                        let at = tmp.to_path_buf();
                        tmp.persist(&s.path).map_err(|e| e.error).with_context(|| {
                            format!("moving the output into place at {}", s.path.display())
                        })?;
                        guard.retain(|p| p != &at);
                    }
                }
            }
            Mode::Prefix {
                folder,
                manifest: mname,
            } => {
                let mut renames = Vec::new();
                let mut kept = Vec::new();
                for s in files {
                    let Some(tmp) = s.tmp else { continue };
                    let at = tmp.keep().context("keeping a temporary output")?;
                    let name = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned());
                    if let (Some(a), Some(b)) = (name(&at), name(&s.path)) {
                        renames.push((a, b));
                    }
                    kept.push(at);
                }
                let written: Vec<&String> = renames.iter().map(|r| &r.1).collect();
                let remove: Vec<String> = self
                    .stale
                    .iter()
                    .filter(|p| !canonical_target(p).is_some_and(|t| self.inputs.contains(&t)))
                    .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
                    .filter(|n| !written.contains(&n))
                    .collect();
                let journal = Journal {
                    pid: std::process::id(),
                    renames,
                    remove,
                };
                let mut guard = claim::pending();
                self.made.clear();
                journal.run(&folder, &mname)?;
                guard.retain(|p| !kept.contains(p));
            }
            Mode::Folder { out, staging } => {
                drop(files);
                let mut guard = claim::pending();
                let moved = if std::fs::symlink_metadata(&out).is_ok() {
                    exchange(&staging, &out)
                } else {
                    std::fs::rename(&staging, &out).with_context(|| {
                        format!("moving the output folder into place at {}", out.display())
                    })
                };
                // After an exchange the staging name holds the earlier folder; after a failed
                // move, the new one. Either goes.
                let _ = std::fs::remove_dir_all(&staging);
                guard.retain(|p| p != &staging);
                moved?;
                self.made.clear();
            }
        }
        Ok(())
    }
}

/// Swaps two folders in one step, so that a reader sees the one or the other, never neither.
/// A file system without the exchange (an old NFS, say) gets the two renames of `swap_aside`.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> Result<()> {
    use rustix::fs::{CWD, RenameFlags, renameat_with};
    match renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE) {
        Ok(()) => Ok(()),
        Err(e) if e == rustix::io::Errno::INVAL || e == rustix::io::Errno::NOSYS => {
            swap_aside(a, b)
        }
        Err(e) => Err(std::io::Error::from(e))
            .with_context(|| format!("swapping the new output folder in at {}", b.display())),
    }
}

#[cfg(not(target_os = "linux"))]
fn exchange(a: &Path, b: &Path) -> Result<()> {
    swap_aside(a, b)
}

/// The earlier folder is moved aside to `.NAME.wingfit-old-PID` first; a writer killed between
/// the two renames leaves it there, and the next writer's `claim::recover` moves it back.
fn swap_aside(a: &Path, b: &Path) -> Result<()> {
    let name = b
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let old = folder_of(b).join(temp_name(&name, "old"));
    std::fs::rename(b, &old).with_context(|| format!("moving {} aside", b.display()))?;
    std::fs::rename(a, b)
        .with_context(|| format!("moving the output folder into place at {}", b.display()))?;
    std::fs::rename(&old, a).with_context(|| format!("removing the earlier {}", b.display()))
}

impl Drop for Outputs {
    fn drop(&mut self) {
        // The claim goes first: its file would keep a folder made for the output from going.
        self._claim.take();
        let mut guard = claim::pending();
        for s in self.files.drain(..) {
            if let Some(t) = s.tmp {
                guard.retain(|p| p != &t.to_path_buf());
            }
        }
        if let Mode::Folder { staging, .. } = &self.mode {
            let _ = std::fs::remove_dir_all(staging);
            guard.retain(|p| p != staging);
        }
        for d in self.made.iter().rev() {
            remove_empty_tree(d);
        }
    }
}
