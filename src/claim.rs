//! What keeps an output whole across writers and interruptions, outside the writing itself:
//!
//! - the claim (`.NAME.wingfit-lock` beside an output, holding the writer's process id) that
//!   keeps a second writer out, and that a dead writer's successor takes over;
//! - the journal of a multi-file commit in a shared folder (`.NAME.wingfit-commit`), which the
//!   next writer of that folder rolls forward when its writer died between two renames;
//! - the sweep of temporary files and folders (`*.wingfit-new-PID*`, `*.wingfit-old-PID*`) that
//!   a killed writer left;
//! - the cleanup on SIGINT and SIGTERM: every temporary path is registered here while it exists,
//!   and the signal thread removes them, under the same lock a commit holds while it renames, so a
//!   signal lands before a commit or after it, never inside.
//!
//! It owns these mechanisms and imports neither wingfit library nor another module of the binary;
//! what an output holds, and its manifest, are `output`'s.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

/// Temporary paths of this process, removed on a signal.
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

pub fn pending() -> MutexGuard<'static, Vec<PathBuf>> {
    PENDING.lock().unwrap_or_else(|e| e.into_inner())
}

pub fn register(p: &Path) {
    pending().push(p.to_path_buf());
}

pub fn unregister(p: &Path) {
    pending().retain(|q| q != p);
}

fn remove_any(p: &Path) {
    match std::fs::symlink_metadata(p) {
        Ok(m) if m.is_dir() => {
            // A worker thread may still be adding a file while the tree goes.
            for _ in 0..5 {
                if std::fs::remove_dir_all(p).is_ok() || !p.exists() {
                    break;
                }
            }
        }
        Ok(_) => {
            let _ = std::fs::remove_file(p);
        }
        Err(_) => {}
    }
}

/// Installs the SIGINT/SIGTERM handler: temporary files go, the previous output stays, and the
/// exit code is 128 + the signal's number, as a shell reports a signal.
pub fn on_signals() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(sig) = signals.forever().next() {
            let paths = pending();
            for p in paths.iter() {
                remove_any(p);
            }
            let name = if sig == SIGINT { "SIGINT" } else { "SIGTERM" };
            eprintln!(
                "interrupted by {name}: nothing of this run was kept; earlier outputs are as they were"
            );
            std::process::exit(128 + sig);
        }
    });
}

/// The folder a path's file is in ("." for a bare name).
pub fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Whether a process runs: Linux's /proc, elsewhere assumed so (a stale claim is then removed by
/// hand, as the message says).
fn alive(pid: u32) -> bool {
    pid == std::process::id()
        || !cfg!(target_os = "linux")
        || Path::new(&format!("/proc/{pid}")).exists()
}

/// The process id in a temporary name `...wingfit-new-PID...` or `...wingfit-old-PID...`.
fn temp_owner(name: &str) -> Option<u32> {
    let i = name
        .find(".wingfit-new-")
        .or_else(|| name.find(".wingfit-old-"))?;
    let digits: String = name[i + 13..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    digits.parse().ok()
}

pub fn temp_name(name: &str, kind: &str) -> String {
    format!(".{name}.wingfit-{kind}-{}", std::process::id())
}

/// A multi-file commit in one folder: the renames (temporary name, final name) and removals,
/// every name relative to the folder.
#[derive(Serialize, Deserialize)]
pub struct Journal {
    pub pid: u32,
    pub renames: Vec<(String, String)>,
    pub remove: Vec<String>,
}

impl Journal {
    /// Writes the journal (atomically), carries it out, and removes it.
    pub fn run(&self, folder: &Path, name: &str) -> Result<()> {
        let path = folder.join(format!(".{name}.wingfit-commit"));
        let tmp = folder.join(temp_name(&format!("{name}.wingfit-commit"), "new"));
        let text = serde_json::to_string(self)?;
        std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
        self.carry_out(folder)?;
        std::fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))
    }

    fn carry_out(&self, folder: &Path) -> Result<()> {
        for (from, to) in &self.renames {
            let (from, to) = (folder.join(from), folder.join(to));
            // Done already when a rerun completes an interrupted commit.
            if from.exists() {
                std::fs::rename(&from, &to)
                    .with_context(|| format!("moving the output into place at {}", to.display()))?;
            }
        }
        for r in &self.remove {
            let p = folder.join(r);
            if std::fs::symlink_metadata(&p).is_ok_and(|m| m.is_file()) {
                std::fs::remove_file(&p)
                    .with_context(|| format!("removing the stale {}", p.display()))?;
            }
        }
        Ok(())
    }
}

/// Completes the commits that dead writers left half done in `folder`, then removes what dead
/// writers left behind. What live writers own is not touched.
pub fn recover(folder: &Path) -> Result<Vec<String>> {
    let mut done = Vec::new();
    let Ok(entries) = std::fs::read_dir(folder) else {
        return Ok(done);
    };
    let names: Vec<String> = entries
        .flatten()
        .filter_map(|e| e.file_name().into_string().ok())
        .collect();
    for n in names.iter().filter(|n| n.ends_with(".wingfit-commit")) {
        let path = folder.join(n);
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        let Ok(j) = serde_json::from_str::<Journal>(&text) else {
            continue;
        };
        if j.pid != std::process::id() && alive(j.pid) {
            continue;
        }
        j.carry_out(folder)?;
        std::fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))?;
        done.push(format!(
            "completed the commit that process {} left unfinished in {}",
            j.pid,
            folder.display()
        ));
    }
    for n in &names {
        if let Some(pid) = temp_owner(n)
            && pid != std::process::id()
            && !alive(pid)
        {
            // An earlier output moved aside by a writer that died before the new one took its
            // place goes back; anything else a dead writer left goes.
            if let Some(i) = n.find(".wingfit-old-")
                && n.starts_with('.')
                && !folder.join(&n[1..i]).exists()
            {
                std::fs::rename(folder.join(n), folder.join(&n[1..i]))
                    .with_context(|| format!("restoring {}", folder.join(&n[1..i]).display()))?;
                done.push(format!(
                    "restored {}, which process {pid} had moved aside",
                    folder.join(&n[1..i]).display()
                ));
                continue;
            }
            remove_any(&folder.join(n));
        }
    }
    Ok(done)
}

/// A claim on an output while a command writes it; dropped, it is released.
pub struct Claim {
    path: Option<PathBuf>,
}

impl Claim {
    /// Claims the output `folder/name`. A folder that does not exist has no writer to meet, and
    /// none is made here, so that a refused command leaves no folder behind.
    pub fn take(folder: &Path, name: &str, shown: &str) -> Result<Claim> {
        if !folder.is_dir() {
            return Ok(Claim { path: None });
        }
        let path = folder.join(format!(".{name}.wingfit-lock"));
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    register(&path);
                    let claim = Claim {
                        path: Some(path.clone()),
                    };
                    writeln!(f, "{}", std::process::id())
                        .with_context(|| format!("writing {}", path.display()))?;
                    for d in recover(folder)? {
                        eprintln!("note: {d}");
                    }
                    return Ok(claim);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(&path).unwrap_or_default();
                    if let Ok(pid) = holder.trim().parse::<u32>()
                        && alive(pid)
                    {
                        anyhow::bail!(
                            "{shown}: another wingfit (process {pid}) is writing it; wait for it, or remove {} if that process is not wingfit",
                            path.display()
                        );
                    }
                    // Its writer is gone: the claim is stale. (A claim being written has no
                    // pid yet for a moment; it is then taken for stale only if still empty.)
                    if holder.trim().is_empty() {
                        std::thread::sleep(std::time::Duration::from_millis(50));
                        let again = std::fs::read_to_string(&path).unwrap_or_default();
                        if !again.trim().is_empty() {
                            continue;
                        }
                    }
                    let _ = std::fs::remove_file(&path);
                }
                Err(e) => {
                    return Err(e).with_context(|| format!("creating {}", path.display()));
                }
            }
        }
        anyhow::bail!("{shown}: could not claim it ({})", path.display())
    }
}

impl Drop for Claim {
    fn drop(&mut self) {
        if let Some(p) = &self.path {
            let _ = std::fs::remove_file(p);
            unregister(p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_carry_their_owner() {
        let n = temp_name("fit", "new");
        assert_eq!(temp_owner(&n), Some(std::process::id()));
        assert_eq!(temp_owner(".r07_xyzpts.csv.wingfit-new-12-abc"), Some(12));
        assert_eq!(temp_owner(".fit.wingfit-old-7"), Some(7));
        assert_eq!(temp_owner("fit.csv"), None);
    }

    #[test]
    fn a_dead_writers_commit_is_completed_and_its_leftovers_swept() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // Process ids above the kernel's pid_max are never alive.
        let dead = 4_194_304 + 17;
        std::fs::write(d.join(".a.csv.wingfit-new-x"), "new a").unwrap();
        std::fs::write(d.join("a.csv"), "old a").unwrap();
        std::fs::write(d.join("b.csv"), "new b").unwrap();
        std::fs::write(d.join("stale.csv"), "old").unwrap();
        let j = Journal {
            pid: dead,
            renames: vec![
                (".a.csv.wingfit-new-x".into(), "a.csv".into()),
                (".b.csv.wingfit-new-x".into(), "b.csv".into()),
            ],
            remove: vec!["stale.csv".into()],
        };
        std::fs::write(
            d.join(".m.json.wingfit-commit"),
            serde_json::to_string(&j).unwrap(),
        )
        .unwrap();
        std::fs::create_dir(d.join(format!(".fit.wingfit-new-{dead}"))).unwrap();
        std::fs::write(d.join(format!(".fit.wingfit-new-{dead}/x")), "x").unwrap();
        // An earlier folder moved aside, its replacement never moved in: it comes back.
        std::fs::create_dir(d.join(format!(".ov.wingfit-old-{dead}"))).unwrap();
        let done = recover(d).unwrap();
        assert_eq!(done.len(), 2, "{done:?}");
        assert!(d.join("ov").is_dir());
        std::fs::remove_dir(d.join("ov")).unwrap();
        assert_eq!(std::fs::read_to_string(d.join("a.csv")).unwrap(), "new a");
        assert_eq!(std::fs::read_to_string(d.join("b.csv")).unwrap(), "new b");
        assert!(!d.join("stale.csv").exists());
        let left: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().into_string().unwrap())
            .collect();
        let mut left = left;
        left.sort();
        assert_eq!(left, ["a.csv", "b.csv"]);
    }
}
