//! glTF 2.0 binary (.glb) of the fitted wing: one skin (root, humerus, forearm, manus and a joint
//! per feather) so that Blender imports one armature, rod meshes rigidly skinned to their joints,
//! animated empties for the markers, and one animation at the capture rate with keyframes only
//! on fitted frames (a viewer interpolates across the others; extras say which frames were fitted,
//! per joint whether the markers placed it, it was carried across a gap or it was not placed, and,
//! per marker keyframe, whether the sample was measured, smoothed or filled). Y up, metres.
//! It owns the glTF document; the skeleton and meshes are the `scene`'s, the keys `clip`'s. It
//! returns bytes or text for the binary to write and imports nothing of `raster`.

use gltf::json;
use json::validation::{Checked::Valid, USize64};
use json::{Accessor, Index, Node};
use nalgebra::Matrix4;
use serde_json::json;
use wingfit_core::V3;

use crate::interchange::clip::{self, ClipOptions};
use crate::scene::fitdir::FitDir;
use crate::scene::frame_runs;
use crate::scene::look;
use crate::scene::rigid::RigidMesh;
use crate::scene::skeleton::{Skeleton, y_up};
use crate::{Error, Result};
use wingfit_core::wing::marker_mesh;

/// The binary chunk being assembled, with glTF's alignment rules.
#[derive(Default)]
struct Bin {
    data: Vec<u8>,
}

impl Bin {
    /// Appends little-endian values, 4-byte aligned; returns (offset, length) in bytes.
    fn push<T: Copy, const N: usize>(&mut self, v: &[T], le: fn(T) -> [u8; N]) -> (usize, usize) {
        self.align(4);
        let off = self.data.len();
        for x in v {
            self.data.extend_from_slice(&le(*x));
        }
        (off, v.len() * N)
    }

    fn align(&mut self, a: usize) {
        while !self.data.len().is_multiple_of(a) {
            self.data.push(0);
        }
    }
}

struct Builder {
    root: json::Root,
    bin: Bin,
}

impl Builder {
    fn view(
        &mut self,
        (offset, len): (usize, usize),
        target: Option<json::buffer::Target>,
    ) -> Index<json::buffer::View> {
        self.root.push(json::buffer::View {
            buffer: Index::new(0),
            byte_length: USize64(len as u64),
            byte_offset: Some(USize64(offset as u64)),
            byte_stride: None,
            extensions: None,
            extras: Default::default(),
            name: None,
            target: target.map(Valid),
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn accessor(
        &mut self,
        view: Index<json::buffer::View>,
        count: usize,
        ct: json::accessor::ComponentType,
        ty: json::accessor::Type,
        min: Option<serde_json::Value>,
        max: Option<serde_json::Value>,
        name: &str,
    ) -> Index<Accessor> {
        self.root.push(Accessor {
            buffer_view: Some(view),
            byte_offset: Some(USize64(0)),
            count: USize64(count as u64),
            component_type: Valid(json::accessor::GenericComponentType(ct)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(ty),
            min,
            max,
            name: (!name.is_empty()).then(|| name.to_owned()),
            normalized: false,
            sparse: None,
        })
    }

    fn floats(
        &mut self,
        v: &[f32],
        ty: json::accessor::Type,
        target: Option<json::buffer::Target>,
        bounds: bool,
        name: &str,
    ) -> Index<Accessor> {
        let width = match ty {
            json::accessor::Type::Scalar => 1,
            json::accessor::Type::Vec3 => 3,
            json::accessor::Type::Vec4 => 4,
            json::accessor::Type::Mat4 => 16,
            _ => 1,
        };
        let (min, max) = if bounds {
            let mut lo = vec![f32::INFINITY; width];
            let mut hi = vec![f32::NEG_INFINITY; width];
            for c in v.chunks(width) {
                for k in 0..width {
                    lo[k] = lo[k].min(c[k]);
                    hi[k] = hi[k].max(c[k]);
                }
            }
            (Some(json!(lo)), Some(json!(hi)))
        } else {
            (None, None)
        };
        let r = self.bin.push(v, f32::to_le_bytes);
        let view = self.view(r, target);
        self.accessor(
            view,
            v.len() / width,
            json::accessor::ComponentType::F32,
            ty,
            min,
            max,
            name,
        )
    }
}

fn extras(v: serde_json::Value) -> json::Extras {
    serde_json::value::to_raw_value(&v).ok()
}

/// glTF stores f32: conversions go through glam, the graphics side's types, in one place.
fn f3(v: V3) -> [f32; 3] {
    glam::DVec3::new(v.x, v.y, v.z).as_vec3().to_array()
}

/// A rotation as glTF stores it: x, y, z, w in f32.
fn quat(q: &nalgebra::UnitQuaternion<f64>) -> [f32; 4] {
    let c = q.coords;
    glam::DQuat::from_xyzw(c.x, c.y, c.z, c.w)
        .as_quat()
        .to_array()
}

/// A rigid mesh: every vertex follows one joint with weight 1.
fn skinned_mesh(b: &mut Builder, name: &str, m: &RigidMesh) -> Index<json::Mesh> {
    use json::accessor::{ComponentType as C, Type as T};
    use json::buffer::Target;
    let pos: Vec<f32> = m.points.iter().flat_map(|p| f3(*p)).collect();
    let jnt: Vec<u16> = m.joints.iter().flat_map(|&j| [j as u16, 0, 0, 0]).collect();
    let idx: Vec<u32> = m.triangles.iter().flatten().map(|&i| i as u32).collect();
    let (pos, jnt, idx) = (&pos[..], &jnt[..], &idx[..]);
    let a_pos = b.floats(
        pos,
        T::Vec3,
        Some(Target::ArrayBuffer),
        true,
        &format!("{name} positions"),
    );
    let r = b.bin.push(jnt, u16::to_le_bytes);
    let v = b.view(r, Some(Target::ArrayBuffer));
    let a_jnt = b.accessor(
        v,
        jnt.len() / 4,
        C::U16,
        T::Vec4,
        None,
        None,
        &format!("{name} joints"),
    );
    let wgt: Vec<f32> = (0..jnt.len() / 4)
        .flat_map(|_| [1.0f32, 0.0, 0.0, 0.0])
        .collect();
    let a_wgt = b.floats(
        &wgt,
        T::Vec4,
        Some(Target::ArrayBuffer),
        false,
        &format!("{name} weights"),
    );
    let r = b.bin.push(idx, u32::to_le_bytes);
    let v = b.view(r, Some(Target::ElementArrayBuffer));
    let a_idx = b.accessor(
        v,
        idx.len(),
        C::U32,
        T::Scalar,
        None,
        None,
        &format!("{name} indices"),
    );
    let mut attributes = std::collections::BTreeMap::new();
    attributes.insert(Valid(json::mesh::Semantic::Positions), a_pos);
    attributes.insert(Valid(json::mesh::Semantic::Joints(0)), a_jnt);
    attributes.insert(Valid(json::mesh::Semantic::Weights(0)), a_wgt);
    let material = look::of(name).map(|l| {
        b.root.push(json::Material {
            name: Some(l.name.into()),
            alpha_mode: Valid(json::material::AlphaMode::Opaque),
            double_sided: l.double_sided,
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: json::material::PbrBaseColorFactor(l.base_color),
                metallic_factor: json::material::StrengthFactor(0.0),
                roughness_factor: json::material::StrengthFactor(l.roughness),
                ..Default::default()
            },
            ..Default::default()
        })
    });
    b.root.push(json::Mesh {
        name: Some(name.into()),
        primitives: vec![json::mesh::Primitive {
            attributes,
            extensions: None,
            extras: Default::default(),
            indices: Some(a_idx),
            material,
            mode: Valid(json::mesh::Mode::Triangles),
            targets: None,
        }],
        weights: None,
        extensions: None,
        extras: Default::default(),
    })
}

/// The document and its binary chunk: the joints' nodes, the skinned meshes, the marker empties,
/// the animation, the cameras and the scene, pushed in that order (the order of the nodes,
/// accessors and buffer views in the file).
fn document(fit: &FitDir, sk: &Skeleton, opts: &ClipOptions) -> Result<(json::Root, Vec<u8>)> {
    let mut b = Builder {
        root: json::Root {
            asset: json::Asset {
                generator: Some(format!("wingfit {}", env!("CARGO_PKG_VERSION"))),
                ..Default::default()
            },
            ..Default::default()
        },
        bin: Bin::default(),
    };
    joint_nodes(&mut b, sk);
    let mesh_nodes = skinned_meshes(&mut b, fit, sk, opts);
    let empties = marker_empties(&mut b, fit, opts);
    let take = animation(&mut b, fit, sk, opts, &empties);
    // For engines: each full wingbeat as a looping animation of its own, after the take.
    let cycles: Vec<json::Animation> = if opts.clip_only && opts.looping.is_none() {
        fit.cycles
            .iter()
            .enumerate()
            .map(|(k, &cycle)| {
                let one = ClipOptions {
                    looping: Some(cycle),
                    ..*opts
                };
                let mut a = animation(&mut b, fit, sk, &one, &empties);
                a.name = Some(format!("wingbeat {}", k + 1));
                a
            })
            .collect()
    } else {
        Vec::new()
    };
    let markers_node = (!opts.clip_only).then(|| {
        b.root.push(Node {
            name: Some("markers".into()),
            children: Some(empties.nodes),
            ..Default::default()
        })
    });
    b.root.push(take);
    for a in cycles {
        b.root.push(a);
    }
    let camera_nodes = cameras(&mut b, fit, opts);
    let scene = b.root.push(json::Scene {
        extensions: None,
        extras: scene_extras(fit, sk, opts),
        name: Some("wingfit".into()),
        nodes: [
            vec![Index::new(0)],
            mesh_nodes,
            markers_node.into_iter().collect(),
            camera_nodes,
        ]
        .concat(),
    });
    b.root.scene = Some(scene);
    b.bin.align(4);
    Ok((b.root, b.bin.data))
}

/// The joints' nodes, node j for joint j, parents before children, with the rest pose as their
/// local transforms.
fn joint_nodes(b: &mut Builder, sk: &Skeleton) {
    let nj = sk.joints.len();
    let mut nodes: Vec<Node> = (0..nj)
        .map(|j| {
            let l = sk.local(&sk.bind, j);
            Node {
                name: Some(sk.joints[j].name.clone()),
                translation: Some(f3(l.translation.vector)),
                rotation: Some(json::scene::UnitQuaternion(quat(&l.rotation))),
                // glTF joints have no length; importers guess one (Blender made the forearm
                // 4 mm). The bone runs along its +Y for this long: a limb to its child joint, a
                // feather to its tip. `bone` is the rig's name for it, which importers keep as
                // a property, so that scripts need not parse the side out of the name.
                // `estimated`: the full bird's joints, which no marker placed (`mirrored`: the
                // other wing; `drawn`: the tail). `other_wing`: the full bird's other wing, which
                // shares the rig's names with the fitted one (fitted to its own markers, or not).
                extras: extras({
                    let jt = &sk.joints[j];
                    let mut e = json!({ "bone": jt.bone });
                    if jt.length > 0.0 {
                        e["length_m"] = json!(jt.length);
                    }
                    if let Some(how) = jt.estimated {
                        e["estimated"] = json!(how);
                    }
                    if sk.bird.as_ref().is_some_and(|b| b.is_other_wing(j)) {
                        e["other_wing"] = json!(true);
                    }
                    e
                }),
                ..Default::default()
            }
        })
        .collect();
    for j in 0..nj {
        if let Some(p) = sk.joints[j].parent {
            nodes[p]
                .children
                .get_or_insert_with(Vec::new)
                .push(Index::new(j as u32));
        }
    }
    for n in nodes {
        b.root.push(n);
    }
}

/// The meshes, all skinned rigidly to the one skin, and their nodes: the bones, the feathers, the
/// wing's surface and (unless the clip is only the wing) the marker mesh.
fn skinned_meshes(
    b: &mut Builder,
    fit: &FitDir,
    sk: &Skeleton,
    opts: &ClipOptions,
) -> Vec<Index<Node>> {
    // Bone and feather meshes, skinned rigidly: each vertex belongs to one joint with weight 1.
    // Two meshes, so that animators can hide the feathers.
    let rods: Vec<(&str, Index<json::Mesh>)> = [("wing bones", false), ("wing feathers", true)]
        .into_iter()
        .map(|(name, feathers)| {
            let m = RigidMesh::rods(fit, sk, |j| j.feather == feathers);
            (name, skinned_mesh(b, name, &m))
        })
        .collect();
    // The study's marker mesh on the fitted markers, rigid on their joints like the rods: it
    // deforms with the one armature, and shows where the fit puts the markers the mesh joins.
    let markers = RigidMesh::markers(fit, sk);
    let marker_mesh =
        (!markers.is_empty() && !opts.clip_only).then(|| skinned_mesh(b, "marker mesh", &markers));
    // The wing's surface, each vertex rigid on its joint: the surface the overlays draw as the
    // wing's silhouette, flat-shaded.
    let surface = RigidMesh::surfaces(fit, sk).unshared();
    let surface_mesh = skinned_mesh(b, "wing surface", &surface);
    let body = RigidMesh::bird_body(fit, sk);
    let body_mesh = (!body.is_empty()).then(|| skinned_mesh(b, "bird body", &body));
    let skin = skin(b, sk);
    let mesh_node = |b: &mut Builder, name: &str, mesh, extras| {
        b.root.push(Node {
            name: Some(name.into()),
            mesh: Some(mesh),
            skin: Some(skin),
            extras,
            ..Default::default()
        })
    };
    let mut nodes: Vec<Index<Node>> = rods
        .into_iter()
        .map(|(name, mesh)| mesh_node(b, name, mesh, Default::default()))
        .collect();
    nodes.push(mesh_node(
        b,
        "wing surface",
        surface_mesh,
        Default::default(),
    ));
    if let Some(m) = body_mesh {
        let e = extras(json!({ "estimated": "drawn: sized from the arm, not measured" }));
        nodes.push(mesh_node(b, "bird body", m, e));
    }
    if let Some(m) = marker_mesh {
        let e = extras(json!({ "vertices": marker_mesh::VERTICES, "placement": "fitted" }));
        nodes.push(mesh_node(b, "marker mesh", m, e));
    }
    nodes
}

/// The skin: every joint, rooted at the root's node, with the rest pose's inverse bind matrices.
fn skin(b: &mut Builder, sk: &Skeleton) -> Index<json::Skin> {
    use json::accessor::Type as T;
    let ibm: Vec<f32> = sk
        .bind
        .iter()
        .flat_map(|g| {
            let m: Matrix4<f64> = g.inverse().to_homogeneous();
            m.as_slice().iter().map(|x| *x as f32).collect::<Vec<_>>()
        })
        .collect();
    let a_ibm = b.floats(&ibm, T::Mat4, None, false, "inverse bind matrices");
    b.root.push(json::Skin {
        extensions: None,
        extras: Default::default(),
        inverse_bind_matrices: Some(a_ibm),
        joints: (0..sk.joints.len() as u32).map(Index::new).collect(),
        name: Some("wing".into()),
        skeleton: Some(Index::new(0)),
    })
}

/// The marker empties: each landmark's track in glTF's axes (none for a clip of the wing only),
/// the node of each landmark that has a sample, and those nodes in order.
struct MarkerEmpties {
    tracks: Vec<Vec<Option<V3>>>,
    node: Vec<Option<Index<Node>>>,
    nodes: Vec<Index<Node>>,
}

/// One empty per marker with a sample, at its first position, its provenance in extras.
fn marker_empties(b: &mut Builder, fit: &FitDir, opts: &ClipOptions) -> MarkerEmpties {
    // A clip for an engine has neither markers nor cameras: only the wing.
    let names: Vec<&str> = if opts.clip_only {
        Vec::new()
    } else {
        fit.markers.landmarks().collect()
    };
    let tracks: Vec<Vec<Option<V3>>> = names
        .iter()
        .map(|l| {
            fit.markers
                .series(l)
                .0
                .iter()
                .map(|p| p.map(y_up))
                .collect()
        })
        .collect();
    let mut node = vec![None; names.len()];
    let mut nodes = Vec::new();
    for (k, l) in names.iter().enumerate() {
        let frames: Vec<usize> = (0..fit.markers.n_frames)
            .filter(|&f| tracks[k][f].is_some())
            .collect();
        let Some(first) = frames.first().and_then(|&f| tracks[k][f]) else {
            continue;
        };
        // Provenance as runs of frames, [first, last, "measured" | "smoothed" | "filled"]: every
        // keyed sample is covered, and a take of thousands of frames stays small.
        let provenance = fit.markers.series(l).1;
        let runs = frame_runs(frames.iter().map(|&f| (f, provenance[f].as_str())));
        let n = b.root.push(Node {
            name: Some(format!("marker {l}")),
            translation: Some(f3(first)),
            extras: extras(json!({ "landmark": l, "provenance_runs": runs })),
            ..Default::default()
        });
        node[k] = Some(n);
        nodes.push(n);
    }
    MarkerEmpties {
        tracks,
        node,
        nodes,
    }
}

/// The animation of the joints and the marker empties, one sampler per channel of the clip
/// (LINEAR, or CUBICSPLINE where keyframe reduction chose it); channels that share key times
/// share one input accessor.
fn animation(
    b: &mut Builder,
    fit: &FitDir,
    sk: &Skeleton,
    opts: &ClipOptions,
    empties: &MarkerEmpties,
) -> json::Animation {
    use json::accessor::Type as T;
    let mut channels = Vec::new();
    let mut samplers = Vec::new();
    let mut inputs: Vec<(Vec<f64>, Index<Accessor>)> = Vec::new();
    // One channel at a time, written as it is made.
    clip::for_each_channel(sk, &empties.tracks, fit.fps, opts, |c| {
        if c.times.is_empty() {
            return;
        }
        let input = match inputs.iter().find(|(t, _)| *t == c.times) {
            Some((_, a)) => *a,
            None => {
                let t: Vec<f32> = c.times.iter().map(|&t| t as f32).collect();
                let a = b.floats(&t, T::Scalar, None, true, "");
                inputs.push((c.times.clone(), a));
                a
            }
        };
        let node = match c.target {
            clip::Target::Joint(j) => Index::new(j as u32),
            clip::Target::Marker(m) => match empties.node[m] {
                Some(n) => n,
                None => return,
            },
        };
        let (path, output) = channel_output(b, &c);
        let interpolation = match c.tangents {
            Some(_) => json::animation::Interpolation::CubicSpline,
            None => json::animation::Interpolation::Linear,
        };
        samplers.push(json::animation::Sampler {
            extensions: None,
            extras: Default::default(),
            input,
            interpolation: Valid(interpolation),
            output,
        });
        channels.push(json::animation::Channel {
            sampler: Index::new(samplers.len() as u32 - 1),
            target: json::animation::Target {
                extensions: None,
                extras: Default::default(),
                node,
                path: Valid(path),
            },
            extensions: None,
            extras: Default::default(),
        });
    });
    let clip_name = if opts.looping.is_some() {
        "wingbeat loop"
    } else {
        "take"
    };
    json::Animation {
        extensions: None,
        extras: Default::default(),
        channels,
        name: Some(clip_name.into()),
        samplers,
    }
}

/// A channel's values as a sampler's output accessor, and the property they animate. With
/// tangents (CUBICSPLINE) each key is its in-tangent, value and out-tangent, as glTF lays them out.
fn channel_output(
    b: &mut Builder,
    c: &clip::Channel,
) -> (json::animation::Property, Index<Accessor>) {
    use json::accessor::Type as T;
    match (&c.values, c.tangents.as_ref()) {
        (clip::Values::Rotation(q), None) if c.short => {
            // Normalized shorts (glTF allows them for rotations): keyframe reduction put the
            // keys on their grid and checked its bound there.
            let data: Vec<i16> = q
                .iter()
                .flat_map(|q| {
                    let v = q.coords;
                    [v.x, v.y, v.z, v.w].map(crate::interchange::reduce::to_i16)
                })
                .collect();
            let r = b.bin.push(&data, i16::to_le_bytes);
            let view = b.view(r, None);
            let a = b.accessor(
                view,
                q.len(),
                json::accessor::ComponentType::I16,
                T::Vec4,
                None,
                None,
                "",
            );
            if let Some(acc) = b.root.accessors.get_mut(a.value()) {
                acc.normalized = true;
            }
            (json::animation::Property::Rotation, a)
        }
        (clip::Values::Translation(v), t) => {
            let data: Vec<f32> = match t {
                Some(clip::Tangents::Translation { ins, outs }) => (0..v.len())
                    .flat_map(|k| [f3(ins[k]), f3(v[k]), f3(outs[k])])
                    .flatten()
                    .collect(),
                _ => v.iter().flat_map(|p| f3(*p)).collect(),
            };
            (
                json::animation::Property::Translation,
                b.floats(&data, T::Vec3, None, false, ""),
            )
        }
        (clip::Values::Rotation(q), t) => {
            let data: Vec<f32> = match t {
                Some(clip::Tangents::Rotation { ins, outs }) => (0..q.len())
                    .flat_map(|k| [f4(&ins[k]), quat(&q[k]), f4(&outs[k])])
                    .flatten()
                    .collect(),
                _ => q.iter().flat_map(quat).collect(),
            };
            (
                json::animation::Property::Rotation,
                b.floats(&data, T::Vec4, None, false, ""),
            )
        }
    }
}

/// A rotation's tangent (quaternion components per second) in f32.
fn f4(v: &nalgebra::Vector4<f64>) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, v.w as f32]
}

/// The session's calibrated cameras and their nodes (none for a clip of the wing only). glTF's
/// perspective camera has no principal point, so that goes into extras, with the image size; the
/// fov and aspect ratio carry fx and fy.
fn cameras(b: &mut Builder, fit: &FitDir, opts: &ClipOptions) -> Vec<Index<Node>> {
    let mut camera_nodes = Vec::new();
    for c in fit.cameras.iter().filter(|_| !opts.clip_only) {
        let (w, h) = (c.image_size[0] as f64, c.image_size[1] as f64);
        let d = &c.decomposition;
        let cam = b.root.push(json::Camera {
            name: Some(c.name.clone()),
            type_: Valid(json::camera::Type::Perspective),
            perspective: Some(json::camera::Perspective {
                aspect_ratio: Some((w * d.fy / (h * d.fx)) as f32),
                yfov: (2.0 * (h / (2.0 * d.fy)).atan()) as f32,
                zfar: Some(1000.0),
                znear: 0.001,
                extensions: None,
                extras: Default::default(),
            }),
            orthographic: None,
            extensions: None,
            extras: extras(json!({ "image_size": c.image_size, "principal_point_px": [d.cx, d.cy], "skew_px": d.skew, "pinhole_max_px": c.pinhole_max_px })),
        });
        // Camera axes (the columns of Blender's rotation) in glTF's Y-up frame.
        let r = nalgebra::Matrix3::from_fn(|i, j| c.blender.rotation[i][j]);
        let cols: Vec<V3> = (0..3).map(|k| y_up(r.column(k).into_owned())).collect();
        let ry = nalgebra::Rotation3::from_basis_unchecked(&[cols[0], cols[1], cols[2]]);
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&ry);
        camera_nodes.push(b.root.push(Node {
            name: Some(format!("camera {}", c.name)),
            camera: Some(cam),
            translation: Some(f3(y_up(V3::from(c.blender.location)))),
            rotation: Some(json::scene::UnitQuaternion(quat(&q))),
            ..Default::default()
        }));
    }
    camera_nodes
}

/// The scene's extras: units, axes, source, rig, side, solver, rates, the clip's options, which
/// frames were fitted, and each joint's status as runs of frames.
fn scene_extras(fit: &FitDir, sk: &Skeleton, opts: &ClipOptions) -> json::Extras {
    let fitted_flags: Vec<bool> = sk.frames.iter().map(Option::is_some).collect();
    // A keyed pose says nothing of how it was found: these say which joints the markers placed
    // and which were carried across a gap or held (an unfitted manus tip rides on the forearm).
    let joint_status: serde_json::Map<String, serde_json::Value> = fit
        .joint_status_runs()
        .into_iter()
        .map(|(name, runs)| (name.to_owned(), json!(runs)))
        .collect();
    extras(json!({
        "units": "m",
        "up": "+y (the capture's +z)",
        "source": fit.path.display().to_string(),
        "rig": fit.rig.name,
        "side": fit.side.as_str(),
        "solver": fit.solver,
        "fps": fit.fps,
        "clip": { "fps": opts.fps, "time_scale": opts.time_scale.unwrap_or(1.0), "clip_only": opts.clip_only, "in_place": opts.in_place, "max_error_mm_deg": opts.max_error, "interpolation": match opts.interpolation { clip::Interpolation::Linear => "linear", clip::Interpolation::Cubic => "cubic" }, "loop_frames": opts.looping },
        "fitted": fitted_flags,
        "joint_status": joint_status,
        "full_bird": sk.bird.as_ref().map(|b| json!({
            "bilateral": if b.other_wing == "fitted" { "fitted" } else { "mirror" },
            "other_wing": b.other_wing,
            "mirrored_joints": sk.joints.iter().filter(|j| j.estimated == Some("mirrored")).map(|j| j.name.clone()).collect::<Vec<_>>(),
            "mirrored_frames": frame_runs(b.mirrored_frames.iter().map(|&f| (f, ())))
                .into_iter()
                .map(|(a, b, ())| [a, b])
                .collect::<Vec<_>>(),
            "midline_left_m": b.midline_left,
            "midline_from": b.midline_from,
        })),
    }))
}

/// The fit as a binary glTF (.glb): the JSON chunk, padded with spaces to 4 bytes, then the
/// binary chunk. Y up, metres; see the module's description for its content.
pub fn to_glb(fit: &FitDir, sk: &Skeleton, opts: &ClipOptions) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    Glb::of(fit, sk, opts)?.write_to(&mut out)?;
    Ok(out)
}

/// A glb made and not yet written: its JSON and binary chunks, which `write_to` writes as they
/// are, not copied into a file-sized buffer first (a long take's is 100 MB), and without the
/// skeleton it was made from.
pub struct Glb(gltf::binary::Glb<'static>);

impl Glb {
    /// `to_glb`'s file, to write.
    pub fn of(fit: &FitDir, sk: &Skeleton, opts: &ClipOptions) -> Result<Glb> {
        let (mut root, bin) = document(fit, sk, opts)?;
        root.push(json::Buffer {
            byte_length: USize64(bin.len() as u64),
            extensions: None,
            extras: Default::default(),
            name: None,
            uri: None,
        });
        let text = json::serialize::to_string(&root)
            .map_err(|e| Error::Invalid(format!("glTF serialisation: {e}")))?;
        let mut text = text.into_bytes();
        while !text.len().is_multiple_of(4) {
            text.push(b' ');
        }
        Ok(Glb(gltf::binary::Glb {
            header: gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                length: (12 + 8 + text.len() + 8 + bin.len()) as u32,
            },
            json: std::borrow::Cow::Owned(text),
            bin: Some(std::borrow::Cow::Owned(bin)),
        }))
    }

    /// Writes the file to `w`.
    pub fn write_to(&self, w: &mut dyn std::io::Write) -> Result<()> {
        self.0
            .to_writer(w)
            .map_err(|e| Error::Invalid(format!("writing the glb: {e}")))
    }
}

/// glTF JSON with the binary data embedded as a base64 data URI: one self-contained file.
pub fn to_gltf(fit: &FitDir, sk: &Skeleton, opts: &ClipOptions) -> Result<String> {
    use base64::Engine;
    let (mut root, bin) = document(fit, sk, opts)?;
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    );
    root.push(json::Buffer {
        byte_length: USize64(bin.len() as u64),
        extensions: None,
        extras: Default::default(),
        name: None,
        uri: Some(uri),
    });
    json::serialize::to_string_pretty(&root)
        .map_err(|e| Error::Invalid(format!("glTF serialisation: {e}")))
}
