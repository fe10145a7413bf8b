//! The fit drawn over one camera's footage, or over a transparent frame for compositing: the
//! wing's silhouette, bones, feathers, the study's marker mesh, the markers as measured (coloured
//! by provenance) and where the fit puts them. Also the wing's mask alone, and the encoders for
//! the frames (PNG, and EXR with linear, premultiplied alpha as compositors expect).
//! It owns the drawing and the encoding; the projection is `view`'s, the poses the `scene`'s. It
//! writes no file (`wingfit overlay` does) and imports nothing of `interchange`.

use tiny_skia::{FillRule, LineCap, LineJoin, Mask, Paint, PathBuilder, Pixmap, Stroke, Transform};
use wingfit_core::V3;
use wingfit_core::capture::Provenance;
use wingfit_core::wing::Pose;
use wingfit_core::wing::marker_mesh;

use crate::raster::view::{View, WingShape};
use crate::scene::fitdir::FitDir;
use crate::scene::skeleton::{FittedMarker, Skeleton};
use crate::{Error, Result};

// Colours (straight RGBA) of the overlay's layers; the README shows them.
/// The fitted wing's silhouette (straight RGBA).
pub const WING: [u8; 4] = [60, 170, 255, 90];
/// The fitted bones: shoulder to elbow to wrist to manus tip (straight RGBA).
pub const BONE: [u8; 4] = [255, 255, 255, 255];
/// The feathers, insertion to tip (straight RGBA).
pub const FEATHER: [u8; 4] = [255, 210, 60, 230];
/// The study's marker mesh on the measured markers (straight RGBA).
pub const MESH: [u8; 4] = [230, 80, 230, 200];
/// The ring of a measured marker sample (straight RGBA).
pub const MEASURED: [u8; 4] = [60, 230, 90, 255];
/// The ring of a smoothed marker sample (straight RGBA).
pub const SMOOTHED: [u8; 4] = [60, 200, 230, 255];
/// The ring of a filled marker sample (straight RGBA).
pub const FILLED: [u8; 4] = [255, 130, 30, 255];
/// The cross where the fit puts a marker (straight RGBA).
pub const FITTED: [u8; 4] = [255, 40, 40, 255];

/// The fit of frame `f`: the skeleton in the capture's axes (`Axes::ZUp`), which gives the
/// feathers even where they were not fitted (they ride on their bone, as in the exports).
pub fn wing_shape(fit: &FitDir, sk: &Skeleton, f: usize) -> Option<WingShape> {
    let pose: Pose = (*fit.joints.get(f)?)?;
    let g = sk.frames.get(f)?.as_ref()?;
    let feathers = sk
        .joints
        .iter()
        .enumerate()
        .filter(|(_, j)| j.feather)
        .map(|(k, j)| {
            let t = g[k].translation.vector;
            (t, t + g[k].rotation * V3::new(0.0, j.length, 0.0))
        })
        .collect();
    Some(WingShape { pose, feathers })
}

fn paint(c: [u8; 4]) -> Paint<'static> {
    let mut p = Paint {
        anti_alias: true,
        ..Default::default()
    };
    p.set_color_rgba8(c[0], c[1], c[2], c[3]);
    p
}

fn stroke(width: f32) -> Stroke {
    Stroke {
        width,
        line_cap: LineCap::Round,
        line_join: LineJoin::Round,
        ..Default::default()
    }
}

/// Draws frame `f` of the fit onto `canvas` (footage, or a transparent frame); `shape` is the
/// frame's `wing_shape`.
pub fn draw(
    canvas: &mut Pixmap,
    view: &View,
    fit: &FitDir,
    sk: &Skeleton,
    fitted: &[FittedMarker],
    f: usize,
    shape: Option<&WingShape>,
) {
    let id = Transform::identity();
    if let Some(shape) = shape {
        if let Some(path) = shape.silhouette(view) {
            canvas.fill_path(&path, &paint(WING), FillRule::Winding, id, None);
        }
        let mut pb = PathBuilder::new();
        for (a, b) in &shape.feathers {
            view.segment(*a, *b, &mut pb);
        }
        if let Some(path) = pb.finish() {
            canvas.stroke_path(&path, &paint(FEATHER), &stroke(1.5), id, None);
        }
        let p = &shape.pose;
        let mut pb = PathBuilder::new();
        for (a, b) in [
            (p.shoulder, p.elbow),
            (p.elbow, p.wrist),
            (p.wrist, p.manus_tip),
        ] {
            view.segment(a, b, &mut pb);
        }
        if let Some(path) = pb.finish() {
            canvas.stroke_path(&path, &paint(BONE), &stroke(2.5), id, None);
        }
    }
    // The study's mesh on the measured markers, in the frames where all of its markers exist.
    let verts: Option<Vec<V3>> = marker_mesh::VERTICES
        .iter()
        .map(|l| fit.markers.get(l, f))
        .collect();
    if let Some(v) = verts {
        let mut pb = PathBuilder::new();
        for t in marker_mesh::TRIANGLES {
            view.polygon(&t.map(|k| v[k]), &mut pb);
        }
        if let Some(path) = pb.finish() {
            canvas.stroke_path(&path, &paint(MESH), &stroke(1.0), id, None);
        }
    }
    for l in fit.markers.landmarks() {
        let Some(p) = fit.markers.get(l, f).and_then(|p| view.project(p)) else {
            continue;
        };
        let c = match fit.markers.provenance(l, f) {
            Provenance::Filled => FILLED,
            Provenance::Smoothed => SMOOTHED,
            _ => MEASURED,
        };
        if let Some(ring) = PathBuilder::from_circle(p.0, p.1, 5.0) {
            canvas.stroke_path(&ring, &paint(c), &stroke(1.5), id, None);
        }
    }
    let mut pb = PathBuilder::new();
    for m in fitted {
        if let Some((x, y)) = sk.marker_at(m, f).and_then(|p| view.project(p)) {
            pb.move_to(x - 3.0, y - 3.0);
            pb.line_to(x + 3.0, y + 3.0);
            pb.move_to(x - 3.0, y + 3.0);
            pb.line_to(x + 3.0, y - 3.0);
        }
    }
    if let Some(path) = pb.finish() {
        canvas.stroke_path(&path, &paint(FITTED), &stroke(1.25), id, None);
    }
}

/// The fitted wings' silhouettes alone (one, or both of a two-wing fit), antialiased coverage
/// 0-255.
pub fn wing_mask<'a>(view: &View, shapes: impl IntoIterator<Item = &'a WingShape>) -> Option<Mask> {
    let [w, h] = view.size;
    let mut mask = Mask::new(w, h)?;
    for path in shapes.into_iter().filter_map(|s| s.silhouette(view)) {
        mask.fill_path(&path, FillRule::Winding, true, Transform::identity());
    }
    Some(mask)
}

fn encode_error(e: impl std::fmt::Display) -> Error {
    Error::Invalid(format!("encoding a frame: {e}"))
}

/// Fast deflate; `filter` is Sub for drawn frames (the cheapest that still compresses well) and
/// Adaptive for grey images, which are small and kept (the sample's footage).
fn encode_png(
    data: &[u8],
    w: u32,
    h: u32,
    colour: image::ExtendedColorType,
    filter: image::codecs::png::FilterType,
) -> Result<Vec<u8>> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, PngEncoder};
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, filter)
        .write_image(data, w, h, colour)
        .map_err(encode_error)?;
    Ok(out)
}

/// PNG: RGB when `opaque` (drawn over footage), else RGBA with straight alpha.
pub fn png(pm: &Pixmap, opaque: bool) -> Result<Vec<u8>> {
    use image::ExtendedColorType::{Rgb8, Rgba8};
    let (w, h) = (pm.width(), pm.height());
    let (data, colour) = if opaque {
        let mut rgb = Vec::with_capacity(pm.data().len() / 4 * 3);
        for p in pm.data().chunks_exact(4) {
            rgb.extend_from_slice(&p[..3]);
        }
        (rgb, Rgb8)
    } else {
        let mut rgba = Vec::with_capacity(pm.data().len());
        for p in pm.pixels() {
            let c = p.demultiply();
            rgba.extend_from_slice(&[c.red(), c.green(), c.blue(), c.alpha()]);
        }
        (rgba, Rgba8)
    };
    encode_png(&data, w, h, colour, image::codecs::png::FilterType::Sub)
}

/// An 8-bit grey PNG (masks, synthetic footage).
pub fn png_grey(data: &[u8], w: u32, h: u32) -> Result<Vec<u8>> {
    encode_png(
        data,
        w,
        h,
        image::ExtendedColorType::L8,
        image::codecs::png::FilterType::Adaptive,
    )
}

/// The sRGB curve undone, for each 8-bit level.
fn srgb_to_linear_table() -> [f32; 256] {
    std::array::from_fn(|i| {
        let c = i as f32 / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    })
}

/// OpenEXR, half-float RGBA: linear colour, premultiplied by alpha as OpenEXR defines it.
pub fn exr(pm: &Pixmap) -> Result<Vec<u8>> {
    use exr::prelude::*;
    let w = pm.width() as usize;
    let px = pm.pixels();
    let lin = srgb_to_linear_table();
    let channels = SpecificChannels::rgba(|Vec2(x, y)| {
        let p: tiny_skia::PremultipliedColorU8 = px[y * w + x];
        let c = p.demultiply();
        let a = c.alpha() as f32 / 255.0;
        (
            f16::from_f32(lin[c.red() as usize] * a),
            f16::from_f32(lin[c.green() as usize] * a),
            f16::from_f32(lin[c.blue() as usize] * a),
            f16::from_f32(a),
        )
    });
    // RLE: lossless, and several times faster to write than ZIP, which matters over 500 frames;
    // transparent frames are mostly runs of zeros anyway.
    let encoding = Encoding {
        compression: Compression::RLE,
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let image = Image::from_encoded_channels((w, pm.height() as usize), encoding, channels);
    let mut buf = std::io::Cursor::new(Vec::new());
    image.write().to_buffered(&mut buf).map_err(encode_error)?;
    Ok(buf.into_inner())
}

/// The fit's joints and the measured markers projected into the camera, one row per frame, in the
/// camera's image convention (as the session states it), lens included: what the overlay draws,
/// as numbers. Empty cells where a point is missing or behind the camera.
pub fn points_csv(view: &View, fit: &FitDir, frames: &[usize]) -> String {
    use std::fmt::Write;
    let landmarks: Vec<&str> = fit.markers.landmarks().collect();
    let mut out = String::from("frame");
    for j in ["shoulder", "elbow", "wrist", "manus_tip"] {
        let _ = write!(out, ",{j}_u,{j}_v");
    }
    for l in &landmarks {
        let _ = write!(out, ",marker_{l}_u,marker_{l}_v,marker_{l}_provenance");
    }
    out.push('\n');
    let cell = |out: &mut String, p: Option<[f64; 2]>| {
        let _ = match p {
            Some([u, v]) => write!(out, ",{u},{v}"),
            None => write!(out, ",,"),
        };
    };
    for &f in frames {
        let _ = write!(out, "{f}");
        let pose = fit.joints.get(f).copied().flatten();
        for k in 0..4 {
            let p = pose.map(|p| [p.shoulder, p.elbow, p.wrist, p.manus_tip][k]);
            cell(&mut out, p.and_then(|p| view.project_image(p)));
        }
        for l in &landmarks {
            let p = fit.markers.get(l, f);
            cell(&mut out, p.and_then(|p| view.project_image(p)));
            let _ = write!(
                out,
                ",{}",
                if p.is_some() {
                    fit.markers.provenance(l, f).as_str()
                } else {
                    ""
                }
            );
        }
        out.push('\n');
    }
    out
}
