//! The geometry drawn for each bone and feather: a thin square rod for a bone and a vane for a
//! feather by default, or the rig's OBJ meshes (read with tobj), modelled in units of the
//! element's length along +Y.
//! It owns the element meshes, read only; the rig names the OBJ files. It imports neither
//! `interchange` nor `raster`, which use these meshes.

use std::path::Path;

use wingfit_core::V3;

use crate::{Error, Result};

/// The geometry of one bone or feather in its own axes: +Y along the element from its head.
#[derive(Debug, Clone)]
pub struct ElementMesh {
    /// Vertices, in units of the element's length until `MeshSet::for_joint` scales them to
    /// metres.
    pub positions: Vec<V3>,
    /// Triangles as indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
}

impl ElementMesh {
    /// A square rod along +Y from the origin: `length` long, `r` its half-width, metres.
    pub fn rod(length: f64, r: f64) -> ElementMesh {
        let mut positions = Vec::new();
        for y in [0.0, length] {
            for (x, z) in [(-r, -r), (r, -r), (r, r), (-r, r)] {
                positions.push(V3::new(x, y, z));
            }
        }
        let triangles = vec![
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [1, 2, 6],
            [1, 6, 5],
            [2, 3, 7],
            [2, 7, 6],
            [3, 0, 4],
            [3, 4, 7],
        ];
        ElementMesh {
            positions,
            triangles,
        }
    }

    /// A flight feather one unit long along +Y, dorsal +Z: a square shaft (the calamus and
    /// rachis) and two vanes that taper to a rounded tip, the outer (leading) vane narrow on -X,
    /// the inner one broad on +X, both drooping ventrally from the shaft as a cambered feather
    /// does. -X is a right wing's distal side, where the leading vane is (a feather's +X is its
    /// +Y cross its dorsal +Z); `RigidMesh::rods` mirrors it for a left wing.
    pub fn vane() -> ElementMesh {
        // Widths as a fraction of the length: a blackbird's remiges are 12-15 mm wide over
        // 55-80 mm, about a third of it the outer vane's.
        const OUTER: f64 = 0.055;
        const INNER: f64 = 0.12;
        const SHAFT: f64 = 0.004;
        // The bare calamus, then the vanes from 10% of the length to the tip.
        let stations = [0.1, 0.2, 0.35, 0.5, 0.65, 0.8, 0.88, 0.94, 0.98];
        let shape = |t: f64| {
            if t < 0.35 {
                (t - 0.1) / 0.25
            } else if t <= 0.8 {
                1.0
            } else {
                (1.0 - ((t - 0.8) / 0.2).powi(2)).max(0.0).sqrt()
            }
        };
        let mut m = ElementMesh::rod(1.0, SHAFT);
        for (side, width) in [(-1.0, OUTER), (1.0, INNER)] {
            let base = m.positions.len() as u32;
            // Per station: the shaft's edge, then the vane's edge, lower by a quarter of its width.
            for &t in &stations {
                let w = width * shape(t);
                m.positions.push(V3::new(side * SHAFT, t, 0.0));
                m.positions.push(V3::new(side * (SHAFT + w), t, -0.25 * w));
            }
            let tip = base + 2 * stations.len() as u32;
            m.positions.push(V3::new(0.0, 1.0, 0.0));
            for k in 0..stations.len() as u32 - 1 {
                let (a, b, c, d) = (
                    base + 2 * k,
                    base + 2 * k + 1,
                    base + 2 * k + 2,
                    base + 2 * k + 3,
                );
                // Wound so that the dorsal face is the front on both sides.
                if side > 0.0 {
                    m.triangles.push([a, b, d]);
                    m.triangles.push([a, d, c]);
                } else {
                    m.triangles.push([a, d, b]);
                    m.triangles.push([a, c, d]);
                }
            }
            let (a, b) = (tip - 2, tip - 1);
            m.triangles
                .push(if side > 0.0 { [a, b, tip] } else { [a, tip, b] });
        }
        m
    }

    /// The same mesh reflected in its YZ plane (X negated), its triangles rewound so that they
    /// still face out: a left wing's feather from a right wing's.
    pub fn mirrored_x(&self) -> ElementMesh {
        ElementMesh {
            positions: self
                .positions
                .iter()
                .map(|p| V3::new(-p.x, p.y, p.z))
                .collect(),
            triangles: self.triangles.iter().map(|t| [t[0], t[2], t[1]]).collect(),
        }
    }

    /// Every object of an OBJ file, triangulated, as one mesh, in the file's units. Err (naming
    /// the file) when it is missing, unreadable, has no faces, or has non-finite vertices or
    /// faces past its vertices.
    pub fn load_obj(path: &Path) -> Result<ElementMesh> {
        if !path.is_file() {
            return Err(Error::Input {
                path: path.to_owned(),
                message: "the rig names this mesh, but there is no such file".into(),
            });
        }
        let opts = tobj::LoadOptions {
            triangulate: true,
            single_index: true,
            ..Default::default()
        };
        let (models, _materials) = tobj::load_obj(path, &opts).map_err(|e| Error::Input {
            path: path.to_owned(),
            message: format!("not a readable OBJ mesh: {e}"),
        })?;
        let mut m = ElementMesh {
            positions: Vec::new(),
            triangles: Vec::new(),
        };
        for model in models {
            let base = m.positions.len() as u32;
            let p = &model.mesh.positions;
            m.positions.extend(
                p.chunks_exact(3)
                    .map(|c| V3::new(c[0] as f64, c[1] as f64, c[2] as f64)),
            );
            m.triangles.extend(
                model
                    .mesh
                    .indices
                    .chunks_exact(3)
                    .map(|t| [base + t[0], base + t[1], base + t[2]]),
            );
        }
        if m.triangles.is_empty() {
            return Err(Error::Input {
                path: path.to_owned(),
                message: "the OBJ mesh has no faces".into(),
            });
        }
        if m.positions.iter().any(|p| p.iter().any(|v| !v.is_finite()))
            || m.triangles
                .iter()
                .flatten()
                .any(|&i| i as usize >= m.positions.len())
        {
            return Err(Error::Input {
                path: path.to_owned(),
                message: "the OBJ mesh has non-finite vertices or faces past its vertices".into(),
            });
        }
        Ok(m)
    }

    fn scaled(&self, s: f64) -> ElementMesh {
        ElementMesh {
            positions: self.positions.iter().map(|p| p * s).collect(),
            triangles: self.triangles.clone(),
        }
    }
}

/// The rig's meshes, when it names any.
#[derive(Debug, Clone, Default)]
pub struct MeshSet {
    /// The mesh drawn for every bone, in units of its length; None: a square rod.
    pub bone: Option<ElementMesh>,
    /// The mesh drawn for every feather, in units of its length; None: a vane.
    pub feather: Option<ElementMesh>,
    /// The full bird's body in metres for the rig's bird, body axes (X forward, Y left, Z up)
    /// from the midline level with the shoulders; None: an ellipsoid.
    pub body: Option<ElementMesh>,
}

impl MeshSet {
    /// The meshes the rig names, read from OBJ files relative to `rig_dir` (a fit directory holds
    /// its rig's meshes beside rig.toml). Err when a named file cannot be read as a mesh.
    pub fn load(rig_dir: &Path, meshes: &wingfit_core::wing::Meshes) -> Result<MeshSet> {
        let load = |f: &Option<String>| {
            f.as_ref()
                .map(|f| ElementMesh::load_obj(&rig_dir.join(f)))
                .transpose()
        };
        Ok(MeshSet {
            bone: load(&meshes.bone)?,
            feather: load(&meshes.feather)?,
            body: load(&meshes.body)?,
        })
    }

    /// The mesh of one joint (`length` and rod `radius`, metres) in its own axes, scaled to its
    /// length: the rig's mesh for a bone or a feather (as `is_feather` says), else a square rod of
    /// that radius for a bone and a vane (`ElementMesh::vane`, a right wing's) for a feather.
    /// None for a joint of no length (the root).
    pub fn for_joint(&self, length: f64, radius: f64, is_feather: bool) -> Option<ElementMesh> {
        if length <= 0.0 {
            return None;
        }
        let own = if is_feather {
            &self.feather
        } else {
            &self.bone
        };
        Some(match own {
            Some(m) => m.scaled(length),
            None if is_feather => ElementMesh::vane().scaled(length),
            None => ElementMesh::rod(length, radius),
        })
    }
}
