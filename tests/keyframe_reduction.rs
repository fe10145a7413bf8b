//! Keyframe reduction on a 2,000-frame take (issue 13, item 8): `wingfit export --format gltf
//! --max-error 0.5`, LINEAR (the default) and `--interpolation cubic`. Read back from the files
//! themselves and played as the glTF spec plays them, at every frame of the take: every animated
//! node's translation within 0.5 mm and its rotation within 0.5 degrees of the full-rate file,
//! and the accessors the skeleton's samplers read (inputs and outputs) at least 3x smaller. The
//! markers keep every sample; the whole animation's bytes and what the bound does to the bones
//! in the scene (joints, rod tips, rotations relative to the scene) are printed.

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use base64::Engine;
use common::{run, stderr};
use gltf::accessor::{DataType, Dimensions};
use nalgebra::{Quaternion, UnitQuaternion, Vector3, Vector4};

const TOL: f64 = 0.5;

/// One sampler as the file holds it: key times, and per key its components (for CUBICSPLINE
/// the in-tangent, value and out-tangent, as the output accessor lays them).
struct Sampler {
    times: Vec<f64>,
    outputs: Vec<Vec<f64>>,
    cubic: bool,
}

/// An accessor's elements as f64, normalized integers decoded as the spec says.
fn read(acc: &gltf::Accessor, blob: &[u8]) -> Vec<Vec<f64>> {
    let view = acc.view().expect("a buffer view");
    let start = view.offset() + acc.offset();
    let width = match acc.dimensions() {
        Dimensions::Scalar => 1,
        Dimensions::Vec3 => 3,
        Dimensions::Vec4 => 4,
        d => panic!("unexpected {d:?} in an animation"),
    };
    let size = acc.data_type().size();
    (0..acc.count())
        .map(|i| {
            (0..width)
                .map(|k| {
                    let at = start + (i * width + k) * size;
                    let b = &blob[at..at + size];
                    match (acc.data_type(), acc.normalized()) {
                        (DataType::F32, _) => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                        (DataType::I16, true) => {
                            (i16::from_le_bytes([b[0], b[1]]) as f64 / 32767.0).max(-1.0)
                        }
                        (t, n) => panic!("unexpected {t:?} (normalized {n}) in an animation"),
                    }
                })
                .collect()
        })
        .collect()
}

/// An animated take as a file holds it.
struct Take {
    /// Per (node, "translation" | "rotation"), its sampler.
    samplers: BTreeMap<(usize, &'static str), Sampler>,
    names: Vec<String>,
    parents: Vec<Option<usize>>,
    /// Each node's translation and rotation where no channel animates it.
    rest: Vec<(Vector3<f64>, UnitQuaternion<f64>)>,
    /// Each node's rod length (extras' length_m; 0 where it has none).
    lengths: Vec<f64>,
    /// Bytes of the accessors the samplers read, each counted once: all of them, and those of
    /// the skeleton's samplers (not the marker empties').
    all_bytes: usize,
    skeleton_bytes: usize,
    /// The capture's frame rate (scene extras).
    fps: f64,
    scene_extras: serde_json::Value,
    node_extras: Vec<serde_json::Value>,
}

/// Reads a .gltf with its buffer in a data URI, as `wingfit export --format gltf` writes it.
fn load(path: &Path) -> Take {
    let text = std::fs::read(path).expect("the gltf is written");
    let g = gltf::Gltf::from_slice(&text).expect("the gltf parses");
    let buffer = g.buffers().next().expect("a buffer");
    let blob = match buffer.source() {
        gltf::buffer::Source::Uri(uri) => {
            let data = uri
                .strip_prefix("data:application/octet-stream;base64,")
                .expect("the buffer is a data URI");
            base64::engine::general_purpose::STANDARD
                .decode(data)
                .expect("base64")
        }
        gltf::buffer::Source::Bin => panic!("a .gltf has no binary chunk"),
    };
    let names: Vec<String> = g
        .nodes()
        .map(|n| n.name().unwrap_or("").to_owned())
        .collect();
    let mut parents = vec![None; names.len()];
    for n in g.nodes() {
        for c in n.children() {
            parents[c.index()] = Some(n.index());
        }
    }
    let rest = g
        .nodes()
        .map(|n| {
            let (t, r, _) = n.transform().decomposed();
            let t = Vector3::new(t[0] as f64, t[1] as f64, t[2] as f64);
            let r = Quaternion::new(r[3] as f64, r[0] as f64, r[1] as f64, r[2] as f64);
            (t, UnitQuaternion::from_quaternion(r))
        })
        .collect();
    let node_extras: Vec<serde_json::Value> = g
        .nodes()
        .map(|n| {
            n.extras().as_ref().map_or(serde_json::Value::Null, |e| {
                serde_json::from_str(e.get()).expect("extras are JSON")
            })
        })
        .collect();
    let lengths = node_extras
        .iter()
        .map(|e| e["length_m"].as_f64().unwrap_or(0.0))
        .collect();
    let scene = g.scenes().next().expect("a scene");
    let scene_extras: serde_json::Value =
        serde_json::from_str(scene.extras().as_ref().expect("the scene has extras").get())
            .expect("extras are JSON");
    let fps = scene_extras["fps"].as_f64().expect("the capture's rate");
    let anim = g.animations().next().expect("an animation");
    assert_eq!(anim.name(), Some("take"));
    let mut samplers = BTreeMap::new();
    let (mut skeleton_acc, mut all_acc) = (BTreeMap::new(), BTreeMap::new());
    for ch in anim.channels() {
        let s = ch.sampler();
        let node = ch.target().node().index();
        let path = match ch.target().property() {
            gltf::animation::Property::Translation => "translation",
            gltf::animation::Property::Rotation => "rotation",
            p => panic!("unexpected {p:?} channel"),
        };
        let cubic = s.interpolation() == gltf::animation::Interpolation::CubicSpline;
        for a in [s.input(), s.output()] {
            let bytes = a.count() * a.size();
            all_acc.insert(a.index(), bytes);
            if !names[node].starts_with("marker ") {
                skeleton_acc.insert(a.index(), bytes);
            }
        }
        let times = read(&s.input(), &blob).into_iter().map(|v| v[0]).collect();
        samplers.insert(
            (node, path),
            Sampler {
                times,
                outputs: read(&s.output(), &blob),
                cubic,
            },
        );
    }
    Take {
        samplers,
        names,
        parents,
        rest,
        lengths,
        all_bytes: all_acc.values().sum(),
        skeleton_bytes: skeleton_acc.values().sum(),
        fps,
        scene_extras,
        node_extras,
    }
}

/// What a player plays at time t (glTF 2.0, Appendix C): lerp or slerp between LINEAR keys; for
/// CUBICSPLINE the Hermite curve with the tangents times the key interval, normalised for a
/// rotation; the first or last key held outside the keys. Components in the file's order (a
/// quaternion's x, y, z, w).
fn play(s: &Sampler, t: f64, rotation: bool) -> Vec<f64> {
    let value = |k: usize| &s.outputs[if s.cubic { 3 * k + 1 } else { k }];
    let n = s.times.len();
    if n == 1 || t <= s.times[0] {
        return value(0).clone();
    }
    if t >= s.times[n - 1] {
        return value(n - 1).clone();
    }
    let k = s.times.partition_point(|&x| x <= t) - 1;
    let dt = s.times[k + 1] - s.times[k];
    let u = (t - s.times[k]) / dt;
    let (a, b) = (value(k), value(k + 1));
    if s.cubic {
        let (out, inn) = (&s.outputs[3 * k + 2], &s.outputs[3 * (k + 1)]);
        let (u2, u3) = (u * u, u * u * u);
        let p: Vec<f64> = (0..a.len())
            .map(|d| {
                (2.0 * u3 - 3.0 * u2 + 1.0) * a[d]
                    + (u3 - 2.0 * u2 + u) * dt * out[d]
                    + (-2.0 * u3 + 3.0 * u2) * b[d]
                    + (u3 - u2) * dt * inn[d]
            })
            .collect();
        if rotation {
            let l = p.iter().map(|x| x * x).sum::<f64>().sqrt();
            return p.iter().map(|x| x / l).collect();
        }
        return p;
    }
    if !rotation {
        return (0..a.len()).map(|d| a[d] + (b[d] - a[d]) * u).collect();
    }
    // Slerp the shorter way, as the spec asks.
    let (qa, qb) = (quat(a), quat(b));
    let qb = if qa.coords.dot(&qb.coords) < 0.0 {
        UnitQuaternion::new_unchecked(-qb.into_inner())
    } else {
        qb
    };
    let q = qa.try_slerp(&qb, u, 1e-12).unwrap_or(qa);
    let c = q.coords;
    vec![c.x, c.y, c.z, c.w]
}

fn quat(v: &[f64]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::from(Vector4::new(v[0], v[1], v[2], v[3])))
}

/// Each node's local translation and rotation at time t: its channels played, its rest
/// elsewhere.
fn locals(tk: &Take, t: f64) -> Vec<(Vector3<f64>, UnitQuaternion<f64>)> {
    (0..tk.names.len())
        .map(|j| {
            let tr = tk
                .samplers
                .get(&(j, "translation"))
                .map_or(tk.rest[j].0, |s| {
                    let p = play(s, t, false);
                    Vector3::new(p[0], p[1], p[2])
                });
            let rot = tk
                .samplers
                .get(&(j, "rotation"))
                .map_or(tk.rest[j].1, |s| quat(&play(s, t, true)));
            (tr, rot)
        })
        .collect()
}

/// Each node's world position and rotation from its locals.
fn world(
    tk: &Take,
    local: &[(Vector3<f64>, UnitQuaternion<f64>)],
) -> Vec<(Vector3<f64>, UnitQuaternion<f64>)> {
    let mut out: Vec<Option<(Vector3<f64>, UnitQuaternion<f64>)>> = vec![None; local.len()];
    // Parents come in any order in a glTF: resolve each chain up to the scene.
    fn resolve(
        j: usize,
        tk: &Take,
        local: &[(Vector3<f64>, UnitQuaternion<f64>)],
        out: &mut [Option<(Vector3<f64>, UnitQuaternion<f64>)>],
    ) -> (Vector3<f64>, UnitQuaternion<f64>) {
        if let Some(w) = out[j] {
            return w;
        }
        let (t, r) = local[j];
        let w = match tk.parents[j] {
            None => (t, r),
            Some(p) => {
                let (pt, pr) = resolve(p, tk, local, out);
                (pt + pr * t, pr * r)
            }
        };
        out[j] = Some(w);
        w
    }
    (0..local.len())
        .map(|j| resolve(j, tk, local, &mut out))
        .collect()
}

/// Writes a 2,000-frame wind-tunnel take of the independent bird, fitted by `wingfit run`.
fn fit_dir(d: &Path) -> std::path::PathBuf {
    let take = d.join("take");
    common::synth(
        &take,
        &[
            "--generator",
            "independent",
            "--wind-tunnel",
            "--frames",
            "2000",
            "--no-footage",
        ],
    );
    let fit = d.join("fit");
    let o = run(&[
        "run",
        take.join("session.toml").to_str().unwrap(),
        "--out",
        fit.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    fit
}

fn export(fit: &Path, out: &Path, extra: &[&str]) -> Take {
    let mut args = vec![
        "export",
        fit.to_str().unwrap(),
        "--format",
        "gltf",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    load(out)
}

/// The angle between two rotations, degrees.
fn degrees(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    2.0 * a.coords.dot(&b.coords).abs().min(1.0).acos().to_degrees()
}

#[test]
fn a_reduced_2000_frame_take_is_3x_smaller_within_its_bound() {
    let dir = tempfile::tempdir().unwrap();
    let fit = fit_dir(dir.path());
    let full = export(&fit, &dir.path().join("full.gltf"), &[]);
    // Every frame of the take: where a channel has no key (a gap, or past its ends) the full file
    // plays something too, and the reduced one must show the same.
    let n_frames = full
        .samplers
        .values()
        .flat_map(|s| s.times.last())
        .fold(0.0f64, |m, &t| m.max(t))
        * full.fps;
    let frames: Vec<f64> = (0..=n_frames.round() as usize)
        .map(|f| f as f64 / full.fps)
        .collect();
    assert!(frames.len() >= 2000, "{} frames", frames.len());
    let full_local: Vec<_> = frames.iter().map(|&t| locals(&full, t)).collect();
    let full_world: Vec<_> = full_local.iter().map(|l| world(&full, l)).collect();
    let animated: BTreeSet<usize> = full.samplers.keys().map(|k| k.0).collect();
    assert!(animated.len() > 20, "{} animated nodes", animated.len());
    for (what, extra) in [
        ("linear", &["--max-error", "0.5"][..]),
        (
            "cubic",
            &["--max-error", "0.5", "--interpolation", "cubic"][..],
        ),
    ] {
        let reduced = export(&fit, &dir.path().join(format!("{what}.gltf")), extra);
        assert_eq!(
            full.samplers.keys().collect::<Vec<_>>(),
            reduced.samplers.keys().collect::<Vec<_>>()
        );
        // `cubic` writes CUBICSPLINE where it takes fewer bytes (the humerus, at least); LINEAR
        // stays LINEAR.
        let cubic = reduced.samplers.values().filter(|s| s.cubic).count();
        assert_eq!(
            cubic > 0,
            what == "cubic",
            "{what}: {cubic} CUBICSPLINE samplers"
        );
        // What the files say of the samples' provenance is the same as at full rate.
        assert_eq!(
            full.scene_extras["joint_status"],
            reduced.scene_extras["joint_status"]
        );
        assert_eq!(full.node_extras, reduced.node_extras);
        let (mut worst_mm, mut worst_deg) = (0.0f64, 0.0f64);
        let (mut joint_mm, mut tip_mm, mut world_deg) = (0.0f64, 0.0f64, 0.0f64);
        for (f, &t) in frames.iter().enumerate() {
            let local = locals(&reduced, t);
            let w = world(&reduced, &local);
            for &j in &animated {
                worst_mm = worst_mm.max((local[j].0 - full_local[f][j].0).norm() * 1e3);
                worst_deg = worst_deg.max(degrees(&local[j].1, &full_local[f][j].1));
                // What the bound does to the bones in the scene, reported, not bounded: rotation
                // errors add up down the chain.
                let (pf, rf) = full_world[f][j];
                joint_mm = joint_mm.max((w[j].0 - pf).norm() * 1e3);
                world_deg = world_deg.max(degrees(&w[j].1, &rf));
                let along = Vector3::new(0.0, reduced.lengths[j], 0.0);
                tip_mm = tip_mm.max(((w[j].0 + w[j].1 * along) - (pf + rf * along)).norm() * 1e3);
            }
        }
        let ratio = full.all_bytes as f64 / reduced.all_bytes as f64;
        let skeleton = full.skeleton_bytes as f64 / reduced.skeleton_bytes as f64;
        println!(
            "{what} at {TOL}: animation accessors {} -> {} bytes ({ratio:.2}x; the skeleton's {} -> {}, {skeleton:.2}x); worst node {worst_mm:.4} mm, {worst_deg:.4} degrees; in the scene, joints {joint_mm:.3} mm, rod tips {tip_mm:.3} mm, rotations {world_deg:.3} degrees",
            full.all_bytes, reduced.all_bytes, full.skeleton_bytes, reduced.skeleton_bytes,
        );
        // f32 keys and times add a few millionths to the bound.
        assert!(
            worst_mm <= TOL + 1e-3 && worst_deg <= TOL + 1e-3,
            "{what}: {worst_mm} mm, {worst_deg} degrees"
        );
        // The keys reduction drops are the skeleton's: the markers, measured data, keep every
        // sample, so the whole animation shrinks less (about 2x).
        assert!(skeleton >= 3.0, "{what}: {skeleton:.2}x");
        assert!(ratio >= 1.8, "{what}: the whole animation {ratio:.2}x");
    }
}
