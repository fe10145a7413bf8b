//! USD (.usda) of the fitted wing: a SkelRoot with a Skeleton and its SkelAnimation, the rods
//! rigidly bound to their joints, and the markers as UsdGeomPoints with time samples and a
//! per-point provenance primvar. The SkelAnimation's customData says, per joint and run of frames,
//! whether the markers placed the joint. Z up, metres, one time code per capture frame.
//!
//! Written as USDA text by hand because no Rust crate that builds on our toolchain writes USD that
//! Pixar's library opens (openusd 0.6 writes unbracketed one-item lists and bad usdc); the suite
//! opens every file with Pixar's usd-core to keep this honest.
//!
//! It owns the USDA text; the skeleton and meshes are the `scene`'s. It returns a `String`, or
//! writes the text to a writer the binary gives as it is made (a long take's is hundreds of MB),
//! and imports nothing of `raster`.

use std::fmt::Write;
use std::ops::Range;

use rayon::prelude::*;

use crate::scene::fitdir::FitDir;
use crate::scene::look::{self, Look};
use crate::scene::rigid::RigidMesh;
use crate::scene::skeleton::{Iso, Skeleton};
use crate::{Error, Result};
use wingfit_core::V3;
use wingfit_core::capture::Provenance;

fn matrix(m: &Iso) -> String {
    // USD matrices are row-major with row vectors: rows are the axes, then the translation.
    let r = m.rotation.to_rotation_matrix();
    let c = |k: usize| r.matrix().column(k).into_owned();
    let t = m.translation.vector;
    let row = |v: V3, w: f64| format!("({}, {}, {}, {w})", v.x, v.y, v.z);
    format!(
        "({}, {}, {}, {})",
        row(c(0), 0.0),
        row(c(1), 0.0),
        row(c(2), 0.0),
        row(t, 1.0)
    )
}

fn v3(v: V3) -> String {
    let mut s = String::new();
    push_tuple(&mut s, "", &[v.x, v.y, v.z]);
    s
}

/// `v` as USDA's float text, rounded to f32, pushed onto `w`: the shortest digits that read
/// back to the same f32, as std's Display finds them, but by zmij and without the formatting
/// machinery, several times faster (Display spent a fifth of a long take's USDA writing on
/// these digits: 200,000 frames, 22 joints, 7 numbers each). zmij writes an integer as `1.0`
/// (trimmed to Display's `1`) and a small or large value with an exponent (`1e-7`, where
/// Display writes every zero), which USD reads alike.
fn push_f32(w: &mut String, v: f64) {
    let v = v as f32;
    if !v.is_finite() {
        w.push_str(&v.to_string());
        return;
    }
    let mut buf = zmij::Buffer::new();
    let s = buf.format_finite(v);
    w.push_str(s.strip_suffix(".0").unwrap_or(s));
}

/// A tuple of f32s, `(a, b, c)`, pushed onto `w` after `sep`.
fn push_tuple(w: &mut String, sep: &str, v: &[f64]) {
    w.push_str(sep);
    w.push('(');
    for (k, &x) in v.iter().enumerate() {
        if k > 0 {
            w.push_str(", ");
        }
        push_f32(w, x);
    }
    w.push(')');
}

/// USD joint paths: each joint's name under its parent's path. A path's names are identifiers,
/// so the side's `.R` is written `_R` (Blender reads either as the side).
fn joint_paths(sk: &Skeleton) -> Vec<String> {
    let mut out: Vec<String> = Vec::with_capacity(sk.joints.len());
    for j in &sk.joints {
        let name = j.name.replace('.', "_");
        let p = match j.parent {
            Some(p) => format!("{}/{name}", out[p]),
            None => name,
        };
        out.push(p);
    }
    out
}

/// A formatting result as this module's: writing into a String fails only if a value's own
/// formatting does.
fn written(r: std::fmt::Result) -> Result<()> {
    r.map_err(|_| Error::Invalid("formatting USDA".into()))
}

/// A material's prim name under `/Wing/Looks`: its name with spaces as underscores.
fn look_prim(l: &Look) -> String {
    l.name.replace(' ', "_")
}

/// `/Wing/Looks`: one UsdPreviewSurface material per look (`scene::look`), which Blender's USD
/// importer and usdview render.
fn looks(w: &mut String) -> Result<()> {
    written(writeln!(w, "    def Scope \"Looks\"\n    {{"))?;
    for l in &look::LOOKS {
        let p = look_prim(l);
        let [r, g, b, a] = l.base_color;
        written(writeln!(
            w,
            "        def Material \"{p}\"\n        {{\n            token outputs:surface.connect = </Wing/Looks/{p}/Surface.outputs:surface>\n            def Shader \"Surface\"\n            {{\n                uniform token info:id = \"UsdPreviewSurface\"\n                color3f inputs:diffuseColor = ({r}, {g}, {b})\n                float inputs:opacity = {a}\n                float inputs:roughness = {}\n                float inputs:metallic = 0\n                token outputs:surface\n            }}\n        }}",
            l.roughness
        ))?;
    }
    written(writeln!(w, "    }}\n"))
}

/// The material binding of a mesh the exports call `mesh` (see `scene::look`), as the lines
/// inside its prim; empty for a mesh without one.
fn binding(mesh: &str) -> String {
    look::of(mesh).map_or(String::new(), |l| {
        format!(
            "        rel material:binding = </Wing/Looks/{}>\n        uniform bool doubleSided = {}\n",
            look_prim(l),
            u8::from(l.double_sided)
        )
    })
}

/// A mesh bound rigidly to the skeleton: vertex k follows joint `joints[k]` with weight 1. `look`
/// names its material (`scene::look`'s mesh names).
fn bound_mesh(w: &mut String, name: &str, look: &str, m: &RigidMesh) -> Result<()> {
    let (pts, tris, joints) = (&m.points, &m.triangles, &m.joints);
    let points: Vec<String> = pts.iter().map(|p| v3(*p)).collect();
    let ji: Vec<String> = joints.iter().map(|j| j.to_string()).collect();
    let weights = vec!["1"; ji.len()];
    written(write!(
        w,
        "    def Mesh \"{name}\" (\n        prepend apiSchemas = [\"SkelBindingAPI\", \"MaterialBindingAPI\"]\n    )\n    {{\n{}",
        binding(look)
    ))?;
    written(writeln!(
        w,
        "        point3f[] points = [{}]",
        points.join(", ")
    ))?;
    written(writeln!(w, "{}", triangle_faces(tris)))?;
    written(writeln!(
        w,
        "        uniform token subdivisionScheme = \"none\""
    ))?;
    written(writeln!(
        w,
        "        int[] primvars:skel:jointIndices = [{}] (\n            elementSize = 1\n            interpolation = \"vertex\"\n        )",
        ji.join(", ")
    ))?;
    written(writeln!(
        w,
        "        float[] primvars:skel:jointWeights = [{}] (\n            elementSize = 1\n            interpolation = \"vertex\"\n        )",
        weights.join(", ")
    ))?;
    written(writeln!(
        w,
        "        matrix4d primvars:skel:geomBindTransform = ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))\n        rel skel:skeleton = </Wing/Skeleton>\n    }}\n"
    ))
}

/// The face attributes of a triangle mesh.
fn triangle_faces(tris: &[[usize; 3]]) -> String {
    let counts = vec!["3"; tris.len()];
    let idx: Vec<String> = tris.iter().flatten().map(|i| i.to_string()).collect();
    format!(
        "        int[] faceVertexCounts = [{}]\n        int[] faceVertexIndices = [{}]",
        counts.join(", "),
        idx.join(", ")
    )
}

fn tokens(v: &[String]) -> String {
    let q: Vec<String> = v.iter().map(|s| format!("\"{s}\"")).collect();
    format!("[{}]", q.join(", "))
}

/// The fit as USDA text: the stage's metadata, then under the SkelRoot `/Wing` the Skeleton with
/// its SkelAnimation, the bound rods and wing surface, the marker mesh, the cameras and the
/// markers' points. Z up (the capture's axes; `sk` must be built with `Axes::ZUp`), metres, one
/// time code per capture frame. Err when no frame was fitted.
pub fn to_usda(fit: &FitDir, sk: &Skeleton) -> Result<String> {
    let mut bytes = Vec::new();
    write_usda(&mut bytes, fit, sk)?;
    String::from_utf8(bytes).map_err(|_| Error::Invalid("USDA text is not UTF-8".into()))
}

/// `to_usda`'s text written to `out` as it is made, never held whole: the per-frame samples are
/// formatted in parallel, a few blocks of frames at a time, and passed on in frame order.
pub fn write_usda(
    out: &mut (dyn std::io::Write + Send),
    fit: &FitDir,
    sk: &Skeleton,
) -> Result<()> {
    let n = fit.joints.len();
    let fitted: Vec<usize> = (0..n).filter(|&f| sk.frames[f].is_some()).collect();
    let (start, end) = match (fitted.first(), fitted.last()) {
        (Some(a), Some(b)) => (*a, *b),
        _ => return Err(Error::Invalid("no frame was fitted".into())),
    };
    let mut u = Usda {
        text: String::new(),
        out,
    };
    stage(&mut u.text, fit, sk, (start, end))?;
    skeleton(&mut u, fit, sk, &fitted)?;
    // Bones and feathers, bound rigidly: one joint per vertex with weight 1; the wing's surface
    // (as the glTF and the overlays have it), its vertices rigid on their joints.
    let w = &mut u.text;
    looks(w)?;
    bound_mesh(
        w,
        "Bones",
        "wing bones",
        &RigidMesh::rods(fit, sk, |j| !j.feather),
    )?;
    bound_mesh(
        w,
        "Feathers",
        "wing feathers",
        &RigidMesh::rods(fit, sk, |j| j.feather),
    )?;
    bound_mesh(
        w,
        "WingSurface",
        "wing surface",
        &RigidMesh::surfaces(fit, sk),
    )?;
    let body = RigidMesh::bird_body(fit, sk);
    if !body.is_empty() {
        bound_mesh(w, "BirdBody", "bird body", &body)?;
    }
    marker_mesh(&mut u, fit)?;
    cameras(&mut u.text, fit)?;
    markers(&mut u, fit)?;
    u.flush()
}

/// The text being written: what is not yet passed to `out`.
struct Usda<'a> {
    text: String,
    out: &'a mut (dyn std::io::Write + Send),
}

impl Usda<'_> {
    /// Passes the text so far to the output.
    fn flush(&mut self) -> Result<()> {
        let r = self.out.write_all(self.text.as_bytes());
        self.text.clear();
        r.map_err(|e| Error::Invalid(format!("writing USDA: {e}")))
    }

    /// Writes the lines of items `0..n`, as `render` writes those of a range of them, in order:
    /// ranges of `BLOCK` items are rendered in parallel, `AT_ONCE` of them at a time, each
    /// group written (and hashed, by an output's writer) while the next one renders.
    fn lines(
        &mut self,
        n: usize,
        render: impl Fn(Range<usize>, &mut String) -> Result<()> + Sync,
    ) -> Result<()> {
        const BLOCK: usize = 256;
        const AT_ONCE: usize = 64;
        self.flush()?;
        let group = |first: usize| -> Vec<Result<String>> {
            (first..n.min(first + BLOCK * AT_ONCE))
                .step_by(BLOCK)
                .collect::<Vec<usize>>()
                .into_par_iter()
                .map(|a| {
                    let mut s = String::new();
                    render(a..n.min(a + BLOCK), &mut s)?;
                    Ok(s)
                })
                .collect()
        };
        fn write(out: &mut (dyn std::io::Write + Send), parts: Vec<Result<String>>) -> Result<()> {
            for part in parts {
                out.write_all(part?.as_bytes())
                    .map_err(|e| Error::Invalid(format!("writing USDA: {e}")))?;
            }
            Ok(())
        }
        let out = &mut *self.out;
        let mut pending = Vec::new();
        for first in (0..n).step_by(BLOCK * AT_ONCE) {
            let parts = std::mem::take(&mut pending);
            let (written, next) = rayon::join(|| write(out, parts), || group(first));
            written?;
            pending = next;
        }
        write(out, pending)
    }
}

/// The stage's metadata (the fitted frames span `start..=end`) and the opening of the SkelRoot,
/// with the units, the rig and which frames were fitted.
fn stage(w: &mut String, fit: &FitDir, sk: &Skeleton, (start, end): (usize, usize)) -> Result<()> {
    let n = fit.joints.len();
    written(writeln!(
        w,
        "#usda 1.0\n(\n    defaultPrim = \"Wing\"\n    doc = \"wingfit: {} wing fitted with the {} solver, from {}\"",
        fit.side.as_str(),
        fit.solver,
        fit.path.display().to_string().replace('"', "'")
    ))?;
    written(writeln!(
        w,
        "    upAxis = \"Z\"\n    metersPerUnit = 1\n    timeCodesPerSecond = {fps}\n    framesPerSecond = {fps}\n    startTimeCode = {start}\n    endTimeCode = {end}\n)\n",
        fps = fit.fps
    ))?;
    written(writeln!(
        w,
        "def SkelRoot \"Wing\" (\n    prepend apiSchemas = [\"SkelBindingAPI\"]\n)\n{{\n    rel skel:skeleton = </Wing/Skeleton>\n    rel skel:animationSource = </Wing/Skeleton/Motion>\n    custom string wingfit:units = \"m\"\n    custom string wingfit:rig = \"{}\"",
        fit.rig.name.replace('"', "'")
    ))?;
    let fitted_flags: Vec<String> = (0..n)
        .map(|f| {
            if sk.frames[f].is_some() {
                "1".into()
            } else {
                "0".into()
            }
        })
        .collect();
    written(writeln!(
        w,
        "    custom int[] wingfit:fitted = [{}]",
        fitted_flags.join(", ")
    ))?;
    // The full bird's joints that no marker placed: the mirrored wing's and the drawn tail's.
    let estimated: Vec<String> = sk
        .joints
        .iter()
        .filter_map(|j| Some(format!("\"{}:{}\"", j.name.replace('.', "_"), j.estimated?)))
        .collect();
    if let Some(b) = &sk.bird {
        written(writeln!(
            w,
            "    custom string[] wingfit:estimatedJoints = [{}]\n    custom double wingfit:midlineLeft = {}\n    custom string wingfit:otherWing = \"{}\"\n    custom int[] wingfit:mirroredFrames = [{}]",
            estimated.join(", "),
            b.midline_left,
            b.other_wing,
            b.mirrored_frames
                .iter()
                .map(|f| f.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ))?;
    }
    written(writeln!(w))
}

/// The Skeleton prim and, inside it, its SkelAnimation.
fn skeleton(u: &mut Usda, fit: &FitDir, sk: &Skeleton, fitted: &[usize]) -> Result<()> {
    let w = &mut u.text;
    let paths = joint_paths(sk);
    // Skeleton: bind transforms in skeleton space (the Wing prim has no transform), rest
    // transforms local to the parent.
    let bind: Vec<String> = sk.bind.iter().map(matrix).collect();
    let rest: Vec<String> = (0..sk.joints.len())
        .map(|j| matrix(&sk.local(&sk.bind, j)))
        .collect();
    written(writeln!(
        w,
        "    def Skeleton \"Skeleton\" (\n        prepend apiSchemas = [\"SkelBindingAPI\"]\n    )\n    {{"
    ))?;
    written(writeln!(
        w,
        "        uniform token[] joints = {}",
        tokens(&paths)
    ))?;
    written(writeln!(
        w,
        "        uniform matrix4d[] bindTransforms = [{}]",
        bind.join(", ")
    ))?;
    written(writeln!(
        w,
        "        uniform matrix4d[] restTransforms = [{}]",
        rest.join(", ")
    ))?;
    written(writeln!(
        w,
        "        rel skel:animationSource = </Wing/Skeleton/Motion>\n"
    ))?;
    animation(u, fit, sk, &paths, fitted)?;
    written(writeln!(u.text, "    }}\n"))
}

/// The SkelAnimation `Motion`: the joints' status as customData, and each joint's local
/// translation and rotation sampled on the fitted frames.
fn animation(
    u: &mut Usda,
    fit: &FitDir,
    sk: &Skeleton,
    paths: &[String],
    fitted: &[usize],
) -> Result<()> {
    written(writeln!(
        u.text,
        "        def SkelAnimation \"Motion\" (\n            customData = {{\n                dictionary joint_status = {{\n{}                }}\n            }}\n        )\n        {{\n            uniform token[] joints = {}",
        joint_status(fit)?,
        tokens(paths)
    ))?;
    written(writeln!(
        u.text,
        "            float3[] translations.timeSamples = {{"
    ))?;
    u.lines(fitted.len(), |r, s| translation_samples(s, sk, &fitted[r]))?;
    written(writeln!(u.text, "            }}"))?;
    let flips = hemisphere_flips(sk, fitted);
    written(writeln!(
        u.text,
        "            quatf[] rotations.timeSamples = {{"
    ))?;
    u.lines(fitted.len(), |r, s| {
        let flips = &flips[r.start * sk.joints.len()..r.end * sk.joints.len()];
        rotation_samples(s, sk, &fitted[r], flips)
    })?;
    written(writeln!(u.text, "            }}"))?;
    let ones: Vec<&str> = vec!["(1, 1, 1)"; sk.joints.len()];
    written(writeln!(
        u.text,
        "            half3[] scales = [{}]\n        }}",
        ones.join(", ")
    ))
}

/// Which joints the markers placed, as runs of frames per joint (the glTF's `joint_status`
/// extras): USD dictionaries hold no mixed arrays, so a run is one entry of each of `first`,
/// `last` and `status`.
fn joint_status(fit: &FitDir) -> Result<String> {
    let mut status = String::new();
    for (name, runs) in fit.joint_status_runs() {
        let col = |f: &dyn Fn(&(usize, usize, &str)) -> String| {
            runs.iter().map(f).collect::<Vec<_>>().join(", ")
        };
        written(writeln!(
            status,
            "                    dictionary {name} = {{\n                        int[] first = [{}]\n                        int[] last = [{}]\n                        string[] status = [{}]\n                    }}",
            col(&|r| r.0.to_string()),
            col(&|r| r.1.to_string()),
            col(&|r| format!("\"{}\"", r.2)),
        ))?;
    }
    Ok(status)
}

/// The time samples of the joints' local translations on the fitted frames `fitted`.
fn translation_samples(w: &mut String, sk: &Skeleton, fitted: &[usize]) -> Result<()> {
    for &f in fitted {
        let Some(g) = &sk.frames[f] else { continue };
        written(write!(w, "                {f}: ["))?;
        for j in 0..sk.joints.len() {
            let t = sk.local(g, j).translation.vector;
            let sep = if j == 0 { "" } else { ", " };
            push_tuple(w, sep, &[t.x, t.y, t.z]);
        }
        written(writeln!(w, "],"))?;
    }
    Ok(())
}

/// Per fitted frame and joint (frame-major), whether the joint's quaternion is written negated:
/// each in the hemisphere of its previous sample, one rotation either sign, but an interpolation
/// of the components between opposite signs swings around. Whether a joint turns over between
/// two frames is found for every frame in parallel; the chain through the frames is then a
/// pass over those answers.
fn hemisphere_flips(sk: &Skeleton, fitted: &[usize]) -> Vec<bool> {
    let nj = sk.joints.len();
    // Each fitted frame's predecessor: the last fitted frame before it that has a skeleton.
    let mut before: Vec<Option<usize>> = Vec::with_capacity(fitted.len());
    let mut last = None;
    for &f in fitted {
        before.push(last);
        if sk.frames[f].is_some() {
            last = Some(f);
        }
    }
    // Per frame and joint, the sign of the quaternion's dot product with its predecessor's:
    // Some(true) negative, Some(false) positive, None zero, not a number, or no predecessor.
    // In runs of frames, each frame's rotations computed once and kept for its successor.
    const RUN: usize = 1024;
    let rotations = |f: Option<usize>| -> Option<Vec<nalgebra::Vector4<f64>>> {
        let g = sk.frames[f?].as_ref()?;
        Some((0..nj).map(|j| sk.local(g, j).rotation.coords).collect())
    };
    let turns: Vec<Option<bool>> = fitted
        .par_chunks(RUN)
        .zip(before.par_chunks(RUN))
        .flat_map_iter(|(frames, before)| {
            let mut prev = rotations(before[0]);
            let mut out = Vec::with_capacity(frames.len() * nj);
            for &f in frames {
                let here = rotations(Some(f));
                let p = prev.take();
                for j in 0..nj {
                    out.push(here.as_ref().zip(p.as_ref()).and_then(|(q, p)| {
                        let d = p[j].dot(&q[j]);
                        if d < 0.0 {
                            Some(true)
                        } else if d > 0.0 {
                            Some(false)
                        } else {
                            None
                        }
                    }));
                }
                // A frame without a skeleton is no one's predecessor.
                prev = here.or(p);
            }
            out
        })
        .collect();
    let mut flips = vec![false; fitted.len() * nj];
    let mut negated = vec![false; nj];
    for (i, &f) in fitted.iter().enumerate() {
        if sk.frames[f].is_none() {
            continue;
        }
        for (j, neg) in negated.iter_mut().enumerate() {
            // Written negated when it points away from its predecessor as written.
            *neg = match turns[i * nj + j] {
                Some(true) => !*neg,
                Some(false) => *neg,
                None => false,
            };
            flips[i * nj + j] = *neg;
        }
    }
    flips
}

/// The time samples of the joints' local rotations on the fitted frames `fitted`, negated where
/// `flips` says (`hemisphere_flips` of these frames).
fn rotation_samples(w: &mut String, sk: &Skeleton, fitted: &[usize], flips: &[bool]) -> Result<()> {
    let nj = sk.joints.len();
    for (i, &f) in fitted.iter().enumerate() {
        let Some(g) = &sk.frames[f] else { continue };
        written(write!(w, "                {f}: ["))?;
        for j in 0..nj {
            let mut q = sk.local(g, j).rotation.coords;
            if flips[i * nj + j] {
                q = -q;
            }
            let sep = if j == 0 { "" } else { ", " };
            // USD writes quaternions real part first.
            push_tuple(w, sep, &[q.w, q.x, q.y, q.z]);
        }
        written(writeln!(w, "],"))?;
    }
    Ok(())
}

/// `v` as USDA's f32 triple, written onto `w` after `sep`.
fn push_v3(w: &mut String, sep: &str, v: V3) {
    push_tuple(w, sep, &[v.x, v.y, v.z]);
}

/// The study's marker mesh, glued to its eight markers, in the frames where all eight exist; none
/// when no frame has all eight.
fn marker_mesh(u: &mut Usda, fit: &FitDir) -> Result<()> {
    let verts = wingfit_core::wing::marker_mesh::VERTICES;
    // Each vertex's track looked up once, not by name at every frame.
    let tracks: Vec<&[Option<V3>]> = verts.iter().map(|l| fit.markers.series(l).0).collect();
    let at = |k: usize, f: usize| tracks[k].get(f).copied().flatten();
    let complete = |f: usize| (0..verts.len()).all(|k| at(k, f).is_some());
    if !(0..fit.markers.n_frames).any(complete) {
        return Ok(());
    }
    let names: Vec<String> = verts.iter().map(|v| v.to_string()).collect();
    let w = &mut u.text;
    written(writeln!(
        w,
        "    def Mesh \"MarkerMesh\" (\n        prepend apiSchemas = [\"MaterialBindingAPI\"]\n    )\n    {{\n{}        custom token[] wingfit:vertices = {}",
        binding("marker mesh"),
        tokens(&names)
    ))?;
    written(writeln!(
        w,
        "{}",
        triangle_faces(&wingfit_core::wing::marker_mesh::TRIANGLES)
    ))?;
    written(writeln!(
        w,
        "        uniform token subdivisionScheme = \"none\""
    ))?;
    written(writeln!(w, "        point3f[] points.timeSamples = {{"))?;
    u.lines(fit.markers.n_frames, |r, w| {
        for f in r.filter(|&f| complete(f)) {
            written(write!(w, "            {f}: ["))?;
            for k in 0..verts.len() {
                if let Some(p) = at(k, f) {
                    push_v3(w, if k == 0 { "" } else { ", " }, p);
                }
            }
            written(writeln!(w, "],"))?;
        }
        Ok(())
    })?;
    written(writeln!(u.text, "        }}\n    }}\n"))
}

/// A camera's name as a USD prim name: letters, digits and underscores, not starting with a digit.
fn prim_name(name: &str) -> String {
    let name: String = name
        .chars()
        .map(|ch| {
            if ch.is_ascii_alphanumeric() || ch == '_' {
                ch
            } else {
                '_'
            }
        })
        .collect();
    if name.starts_with(|ch: char| ch.is_ascii_digit()) {
        format!("cam_{name}")
    } else {
        name
    }
}

/// The session's calibrated cameras under `/Wing/Cameras`, when it has any: the same transform as
/// the Blender camera (both look down -Z with +Y up), and the attributes `wingfit cameras` prints.
fn cameras(w: &mut String, fit: &FitDir) -> Result<()> {
    if fit.cameras.is_empty() {
        return Ok(());
    }
    written(writeln!(w, "    def Xform \"Cameras\"\n    {{"))?;
    for c in &fit.cameras {
        let r = &c.blender.rotation;
        let l = c.blender.location;
        // USD rows are the camera's axes (the columns of the rotation), then its position.
        let m = format!(
            "(({}, {}, {}, 0), ({}, {}, {}, 0), ({}, {}, {}, 0), ({}, {}, {}, 1))",
            r[0][0],
            r[1][0],
            r[2][0],
            r[0][1],
            r[1][1],
            r[2][1],
            r[0][2],
            r[1][2],
            r[2][2],
            l[0],
            l[1],
            l[2]
        );
        let u = &c.usd;
        written(writeln!(
            w,
            "        def Camera \"{}\"\n        {{",
            prim_name(&c.name)
        ))?;
        written(writeln!(
            w,
            "            matrix4d xformOp:transform = {m}\n            uniform token[] xformOpOrder = [\"xformOp:transform\"]"
        ))?;
        written(writeln!(
            w,
            "            float focalLength = {}\n            float horizontalAperture = {}\n            float verticalAperture = {}",
            u.focal_length, u.horizontal_aperture, u.vertical_aperture
        ))?;
        written(writeln!(
            w,
            "            float horizontalApertureOffset = {}\n            float verticalApertureOffset = {}",
            u.horizontal_aperture_offset, u.vertical_aperture_offset
        ))?;
        written(writeln!(
            w,
            "            float2 clippingRange = (0.001, 1000)\n            custom int2 wingfit:imageSize = ({}, {})\n        }}",
            c.image_size[0], c.image_size[1]
        ))?;
    }
    written(writeln!(w, "    }}\n"))
}

/// The markers as UsdGeomPoints: the points present in each frame, with stable ids and their
/// provenance; then the SkelRoot's closing brace.
fn markers(u: &mut Usda, fit: &FitDir) -> Result<()> {
    let names: Vec<&str> = fit.markers.landmarks().collect();
    let landmark_tokens: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    written(writeln!(
        u.text,
        "    def Points \"Markers\"\n    {{\n        custom token[] wingfit:landmarks = {}",
        tokens(&landmark_tokens)
    ))?;
    let n = fit.markers.n_frames;
    // Each frame's points, their ids and their provenance: the markers present in it.
    // Each landmark's track looked up once, not by name at every frame.
    let tracks: Vec<(&[Option<V3>], &[Provenance])> =
        names.iter().map(|l| fit.markers.series(l)).collect();
    let tracks = &tracks[..];
    let at = move |k: usize, f: usize| tracks[k].0.get(f).copied().flatten();
    let present = move |f: usize| (0..tracks.len()).filter(move |&k| at(k, f).is_some());
    written(writeln!(
        u.text,
        "        point3f[] points.timeSamples = {{"
    ))?;
    u.lines(n, |r, w| {
        for f in r {
            written(write!(w, "            {f}: ["))?;
            for (i, k) in present(f).enumerate() {
                if let Some(p) = at(k, f) {
                    push_v3(w, if i == 0 { "" } else { ", " }, p);
                }
            }
            written(writeln!(w, "],"))?;
        }
        Ok(())
    })?;
    written(writeln!(u.text, "        }}"))?;
    written(writeln!(u.text, "        int64[] ids.timeSamples = {{"))?;
    u.lines(n, |r, w| {
        for f in r {
            written(write!(w, "            {f}: ["))?;
            for (i, k) in present(f).enumerate() {
                written(write!(w, "{}{k}", if i == 0 { "" } else { ", " }))?;
            }
            written(writeln!(w, "],"))?;
        }
        Ok(())
    })?;
    written(writeln!(u.text, "        }}"))?;
    written(writeln!(u.text, "        float[] widths = [0.002]"))?;
    written(writeln!(
        u.text,
        "        token[] primvars:provenance (\n            interpolation = \"vertex\"\n        )\n        token[] primvars:provenance.timeSamples = {{"
    ))?;
    u.lines(n, |r, w| {
        for f in r {
            written(write!(w, "            {f}: ["))?;
            for (i, k) in present(f).enumerate() {
                let sep = if i == 0 { "" } else { ", " };
                let pv = tracks[k].1[f].as_str();
                written(write!(w, "{sep}\"{pv}\""))?;
            }
            written(writeln!(w, "],"))?;
        }
        Ok(())
    })?;
    written(writeln!(u.text, "        }}\n    }}\n}}"))
}
