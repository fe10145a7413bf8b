//! `wingfit info`: prints what wingfit-core's `info` finds in a capture file.

use std::path::PathBuf;

use anyhow::Result;
use wingfit_core::info::summarise;

#[derive(clap::Args)]
pub struct Args {
    /// A DLTdv or Argus xypts, xyzpts, xyzres, offsets, coefficient or camera-profile file, or a
    /// C3D, TRC or anipose 3D file.
    file: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<()> {
    let s = summarise(&a.file)?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&s)?);
        return Ok(());
    }
    let kind = serde_json::to_value(s.kind)?;
    outln!("{}: {}", a.file.display(), kind.as_str().unwrap_or("?"));
    outln!(
        "  points: {}  cameras: {}  frames: {}",
        s.points.len(),
        s.cameras,
        s.frames
    );
    if !s.tracks.is_empty() {
        outln!(
            "  {:<20} {:>6} {:>8} {:>7} {:>7} {:>5} {:>8}",
            "point",
            "camera",
            "present",
            "first",
            "last",
            "gaps",
            "longest"
        );
        for t in &s.tracks {
            let cam = t.camera.map_or("-".to_owned(), |c| c.to_string());
            let opt = |v: Option<usize>| v.map_or("-".to_owned(), |v| v.to_string());
            outln!(
                "  {:<20} {:>6} {:>8} {:>7} {:>7} {:>5} {:>8}",
                t.point,
                cam,
                t.present,
                opt(t.first_frame),
                opt(t.last_frame),
                t.gaps,
                t.longest_gap
            );
        }
    }
    Ok(())
}
