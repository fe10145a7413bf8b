//! How the binary shows progress: an indicatif bar on a terminal, JSON lines on stderr for the
//! Blender add-on (`--progress json`), or nothing.
//! It owns the display only: what is counted is wingfit-core's (`Progress`), and this is the one
//! module that uses indicatif.

use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use clap::ValueEnum;
use indicatif::{ProgressBar, ProgressStyle};
use wingfit_core::progress::Progress;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Mode {
    /// A bar when stderr is a terminal, otherwise nothing.
    Auto,
    Bar,
    /// One JSON object per line on stderr: {"task", "done", "total"}.
    Json,
    None,
}

pub struct Reporter {
    mode: Mode,
    bar: Mutex<Option<ProgressBar>>,
    task: Mutex<String>,
    total: AtomicU64,
    done: AtomicU64,
    /// One more than the last percentage emitted as JSON (0: none yet), so that a million small
    /// steps do not flood the add-on and a count never goes back.
    last_pct: AtomicU64,
}

impl Reporter {
    pub fn new(mode: Mode) -> Self {
        let mode = match mode {
            Mode::Auto if std::io::stderr().is_terminal() => Mode::Bar,
            Mode::Auto => Mode::None,
            m => m,
        };
        Reporter {
            mode,
            bar: Mutex::new(None),
            task: Mutex::new(String::new()),
            total: AtomicU64::new(0),
            done: AtomicU64::new(0),
            last_pct: AtomicU64::new(0),
        }
    }

    fn emit_json(&self, done: u64) {
        let total = self.total.load(Ordering::Relaxed);
        let pct = (done * 100).checked_div(total).unwrap_or(100);
        // Workers advance in parallel: a count computed earlier may arrive later. Deciding and
        // writing under stderr's lock keeps the lines in order, and a smaller count is dropped.
        let mut err = std::io::stderr().lock();
        if self.last_pct.load(Ordering::Relaxed) > pct {
            return;
        }
        self.last_pct.store(pct + 1, Ordering::Relaxed);
        let task = self.task.lock().map(|t| t.clone()).unwrap_or_default();
        let line = serde_json::json!({ "task": task, "done": done, "total": total });
        let _ = writeln!(err, "{line}");
    }
}

impl Progress for Reporter {
    fn start(&self, label: &str, total: u64) {
        self.total.store(total, Ordering::Relaxed);
        self.done.store(0, Ordering::Relaxed);
        self.last_pct.store(0, Ordering::Relaxed);
        if let Ok(mut t) = self.task.lock() {
            *t = label.to_owned();
        }
        match self.mode {
            Mode::Bar => {
                let bar = ProgressBar::new(total);
                if let Ok(style) =
                    ProgressStyle::with_template("{msg:28} {wide_bar} {pos}/{len} {eta}")
                {
                    bar.set_style(style);
                }
                bar.set_message(label.to_owned());
                if let Ok(mut b) = self.bar.lock() {
                    *b = Some(bar);
                }
            }
            Mode::Json => self.emit_json(0),
            _ => {}
        }
    }

    fn advance(&self, n: u64) {
        let done = self.done.fetch_add(n, Ordering::Relaxed) + n;
        match self.mode {
            Mode::Bar => {
                if let Ok(b) = self.bar.lock()
                    && let Some(b) = b.as_ref()
                {
                    b.set_position(done);
                }
            }
            Mode::Json => self.emit_json(done),
            _ => {}
        }
    }

    fn finish(&self) {
        match self.mode {
            Mode::Bar => {
                if let Ok(mut b) = self.bar.lock()
                    && let Some(b) = b.take()
                {
                    b.finish_and_clear();
                }
            }
            Mode::Json => self.emit_json(self.total.load(Ordering::Relaxed)),
            _ => {}
        }
    }
}
