//! A camera's footage: an image sequence named by a printf pattern (`footage/side/%05d.png`) or a
//! folder of images (PNG, JPEG or EXR), its frames matched to the capture's by the camera's
//! `offset`, checked against the camera's image size and read as opaque RGBA; and the synthetic
//! footage `wingfit synth` renders for its cameras.
//! It owns reading footage and rendering the synthetic kind; it returns pixels and writes no file
//! (`wingfit synth` does), and of the exporters it imports only `view`, nothing of `interchange`.

use std::path::{Path, PathBuf};

use tiny_skia::{BlendMode, Color, FillRule, Paint, PathBuilder, Pixmap, Transform};
use wingfit_core::V3;
use wingfit_core::session::CameraSpec;

use crate::raster::view::{View, WingShape};
use crate::{Error, Result};

enum Frames {
    /// The pattern split around its `%0Nd`: prefix, width, suffix.
    Pattern(String, usize, String),
    Folder(Vec<PathBuf>),
}

/// One session camera's footage: where each capture frame's image is, and the size it must have.
pub struct Footage {
    camera: String,
    size: [u32; 2],
    offset: i64,
    frames: Frames,
}

const EXTENSIONS: [&str; 4] = ["png", "jpg", "jpeg", "exr"];

fn bad(path: &Path, message: impl Into<String>) -> Error {
    Error::Input {
        path: path.to_owned(),
        message: message.into(),
    }
}

impl Footage {
    /// The footage of a session camera, if it names any.
    pub fn open(spec: &CameraSpec) -> Result<Option<Footage>> {
        let Some(p) = &spec.footage else {
            return Ok(None);
        };
        let frames = if p.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| bad(p, e.to_string()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.extension()
                        .and_then(|e| e.to_str())
                        .is_some_and(|e| EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
                })
                .collect();
            files.sort();
            if files.is_empty() {
                return Err(bad(p, "the footage folder has no PNG, JPEG or EXR images"));
            }
            Frames::Folder(files)
        } else {
            let s = p.to_string_lossy();
            let (prefix, rest) = s.rsplit_once('%').ok_or_else(|| {
                bad(
                    p,
                    "footage is neither a folder nor a sequence pattern with %d (such as footage/side/%05d.png)",
                )
            })?;
            let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
            let suffix = rest[digits.len()..]
                .strip_prefix('d')
                .ok_or_else(|| bad(p, "a sequence pattern numbers its frames with %d or %0Nd"))?;
            Frames::Pattern(
                prefix.to_owned(),
                digits.parse().unwrap_or(0),
                suffix.to_owned(),
            )
        };
        Ok(Some(Footage {
            camera: spec.name.clone(),
            size: spec.image_size,
            offset: spec.offset,
            frames,
        }))
    }

    /// The image that shows capture frame `f`.
    pub fn path(&self, f: usize) -> Result<PathBuf> {
        let n = f as i64 + self.offset;
        let missing = |what: String| {
            Error::Invalid(format!(
                "camera {}: no footage for capture frame {f} ({what}; offset {})",
                self.camera, self.offset
            ))
        };
        if n < 0 {
            return Err(missing(format!("it would be footage frame {n}")));
        }
        match &self.frames {
            Frames::Pattern(pre, w, suf) => {
                let p = PathBuf::from(format!("{pre}{n:0w$}{suf}", w = *w));
                if p.is_file() {
                    Ok(p)
                } else {
                    Err(missing(format!("{} does not exist", p.display())))
                }
            }
            Frames::Folder(files) => files
                .get(n as usize)
                .cloned()
                .ok_or_else(|| missing(format!("the folder has {} images", files.len()))),
        }
    }

    /// Checks, before anything is drawn, that every frame exists and has the camera's size.
    pub fn check(&self, frames: &[usize]) -> Result<()> {
        for &f in frames {
            let p = self.path(f)?;
            let (w, h) = image::image_dimensions(&p).map_err(|e| bad(&p, e.to_string()))?;
            if [w, h] != self.size {
                return Err(bad(
                    &p,
                    format!(
                        "the image is {w}x{h}, but camera {} is {}x{} (image_size in the session)",
                        self.camera, self.size[0], self.size[1]
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Capture frame `f`'s image, opaque, as 8-bit sRGB. EXR footage is linear and is encoded to
    /// sRGB so that it is drawn over as it would be shown.
    pub fn read(&self, f: usize) -> Result<Pixmap> {
        let p = self.path(f)?;
        let img = image::open(&p).map_err(|e| bad(&p, e.to_string()))?;
        let is_exr = p.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr"));
        // Footage is mostly 8-bit grey or RGB: widen it directly, since the general conversion
        // costs more than drawing and encoding the frame together.
        let rgba: Vec<u8> = match &img {
            _ if is_exr => img
                .to_rgb32f()
                .pixels()
                .flat_map(|px| {
                    let [r, g, b] = px.0.map(linear_to_srgb);
                    [r, g, b, 255]
                })
                .collect(),
            image::DynamicImage::ImageLuma8(g) => {
                let mut v = Vec::with_capacity(g.len() * 4);
                for &l in g.as_raw() {
                    v.extend_from_slice(&[l, l, l, 255]);
                }
                v
            }
            image::DynamicImage::ImageRgb8(c) => {
                let mut v = Vec::with_capacity(c.len() / 3 * 4);
                for px in c.as_raw().chunks_exact(3) {
                    v.extend_from_slice(&[px[0], px[1], px[2], 255]);
                }
                v
            }
            other => {
                let mut v = other.to_rgba8().into_raw();
                for px in v.chunks_exact_mut(4) {
                    px[3] = 255;
                }
                v
            }
        };
        let size = tiny_skia::IntSize::from_wh(img.width(), img.height())
            .ok_or_else(|| bad(&p, "the image is empty"))?;
        Pixmap::from_vec(rgba, size).ok_or_else(|| bad(&p, "the image could not be drawn on"))
    }
}

/// A linear-light value (clamped to 0-1) as an 8-bit sRGB level.
pub fn linear_to_srgb(c: f32) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// The synthetic footage's background grey level (8-bit).
pub const BACKGROUND: u8 = 16;
/// The grey level of the wing's silhouette in the synthetic footage (8-bit).
pub const WING: u8 = 90;
/// What a marker dot adds to what lies under it, at its centre when it stands still.
pub const DOT: u8 = 140;
/// A marker dot's radius in the synthetic footage, pixels.
pub const DOT_RADIUS: f32 = 2.5;

/// One synthetic footage frame, 8-bit grey: a dark background, the wing's grey silhouette, and a
/// bright dot for each visible marker, drawn at each of its positions during the exposure so that
/// it smears along its path as a 2 ms shutter would smear it.
pub fn synthetic_frame(view: &View, wing: Option<&WingShape>, dots: &[Vec<V3>]) -> Vec<u8> {
    let [w, h] = view.size;
    let Some(mut pm) = Pixmap::new(w, h) else {
        return Vec::new();
    };
    pm.fill(Color::from_rgba8(BACKGROUND, BACKGROUND, BACKGROUND, 255));
    let mut paint = Paint {
        anti_alias: true,
        ..Default::default()
    };
    if let Some(path) = wing.and_then(|s| s.silhouette(view)) {
        paint.set_color_rgba8(WING, WING, WING, 255);
        pm.fill_path(
            &path,
            &paint,
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
    // Additive, so that the exposure integrates: each of n positions adds 1/n of the dot.
    paint.blend_mode = BlendMode::Plus;
    for samples in dots {
        let n = samples.len().max(1) as f32;
        let v = DOT as f32 / n / 255.0;
        paint.set_color(Color::from_rgba(v, v, v, 1.0).unwrap_or(Color::WHITE));
        for p in samples {
            let Some((x, y)) = view.project(*p) else {
                continue;
            };
            if let Some(c) = PathBuilder::from_circle(x, y, DOT_RADIUS) {
                pm.fill_path(&c, &paint, FillRule::Winding, Transform::identity(), None);
            }
        }
    }
    pm.data().chunks_exact(4).map(|px| px[0]).collect()
}

/// A marker's positions during the exposure of frame `f`: `n` instants spread evenly over a
/// shutter of `shutter` frames centred on the frame, on the Catmull-Rom curve through the
/// per-frame positions (a synthetic bird is smooth, so this is its path to well under a pixel).
pub fn exposure(track: &[V3], f: usize, shutter: f64, n: usize) -> Vec<V3> {
    let last = track.len().saturating_sub(1);
    let at = |i: i64| track[i.clamp(0, last as i64) as usize];
    (0..n)
        .map(|k| {
            let t = f as f64 + shutter * ((k as f64 + 0.5) / n as f64 - 0.5);
            let i = t.floor() as i64;
            let s = t - i as f64;
            let (p0, p1, p2, p3) = (at(i - 1), at(i), at(i + 1), at(i + 2));
            let s2 = s * s;
            let s3 = s2 * s;
            (p1 * 2.0
                + (p2 - p0) * s
                + (p0 * 2.0 - p1 * 5.0 + p2 * 4.0 - p3) * s2
                + (p1 * 3.0 - p0 - p2 * 3.0 + p3) * s3)
                * 0.5
        })
        .collect()
}
