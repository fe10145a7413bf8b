//! Meshes bound rigidly to the skeleton (each vertex follows one joint with weight 1), in the bind
//! pose's world frame: the bone and feather rods, the wing's surface and the study's marker mesh.
//! glTF and USD write the same meshes from here.
//! It owns the binding only: the meshes come from `mesh` (through the fit directory) and
//! `surface`, the poses from `skeleton`, and it imports neither `interchange` nor `raster`.

use nalgebra::Point3;
use wingfit_core::V3;
use wingfit_core::wing::marker_mesh;

use crate::scene::fitdir::FitDir;
use crate::scene::skeleton::{self, Skeleton};
use crate::scene::surface::{self, Vertex};

/// A triangle mesh whose every vertex follows one skeleton joint with weight 1, its points placed
/// in the bind pose in the skeleton's axes.
#[derive(Debug, Clone, Default)]
pub struct RigidMesh {
    /// The vertices in the bind pose, metres, in the skeleton's axes.
    pub points: Vec<V3>,
    /// The joint each point follows (an index into `Skeleton::joints`), one per point.
    pub joints: Vec<usize>,
    /// Triangles as indices into `points`.
    pub triangles: Vec<[usize; 3]>,
}

impl RigidMesh {
    fn point(&mut self, joint: usize, p: V3) -> usize {
        self.points.push(p);
        self.joints.push(joint);
        self.points.len() - 1
    }

    /// Whether the mesh has no triangles (it then draws nothing and is not written).
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The rods of the joints `which` keeps (bones, feathers or both), from the rig's meshes.
    pub fn rods(fit: &FitDir, sk: &Skeleton, which: impl Fn(&skeleton::Joint) -> bool) -> Self {
        let mut m = RigidMesh::default();
        for (j, joint) in sk.joints.iter().enumerate().filter(|(_, jt)| which(jt)) {
            let Some(e) = fit
                .meshes
                .for_joint(joint.length, joint.radius, joint.feather)
            else {
                continue;
            };
            let base = m.points.len();
            for p in &e.positions {
                m.point(j, (sk.bind[j] * Point3::from(*p)).coords);
            }
            m.triangles
                .extend(e.triangles.iter().map(|t| t.map(|i| base + i as usize)));
        }
        m
    }

    /// The wing's surface (vanes, propatagium, inner wing), a vertex shared by the triangles
    /// that meet at it.
    pub fn surface(fit: &FitDir, sk: &Skeleton) -> Self {
        let mut m = RigidMesh::default();
        let mut seen: Vec<(Vertex, usize)> = Vec::new();
        for tri in surface::triangles(fit.rig.feathers.len()) {
            let t = tri.map(|v| {
                if let Some(&(_, k)) = seen.iter().find(|(x, _)| *x == v) {
                    return k;
                }
                let (j, local) = skeleton::surface_vertex(sk, v);
                let k = m.point(j, sk.bind[j].transform_point(&Point3::from(local)).coords);
                seen.push((v, k));
                k
            });
            m.triangles.push(t);
        }
        m
    }

    /// The study's marker mesh on the fitted markers, rigid on their joints, without the
    /// triangles of markers the fit does not place.
    pub fn markers(fit: &FitDir, sk: &Skeleton) -> Self {
        let fitted = skeleton::fitted_markers(fit, sk);
        let vertex: Vec<Option<&skeleton::FittedMarker>> = marker_mesh::VERTICES
            .iter()
            .map(|v| fitted.iter().find(|m| m.landmark == *v))
            .collect();
        let mut m = RigidMesh::default();
        for tri in marker_mesh::TRIANGLES {
            let placed: Option<Vec<&skeleton::FittedMarker>> =
                tri.iter().map(|&k| vertex[k]).collect();
            let Some(placed) = placed else { continue };
            let t: Vec<usize> = placed
                .iter()
                .map(|f| {
                    m.point(
                        f.joint,
                        sk.bind[f.joint].transform_point(&f.local.into()).coords,
                    )
                })
                .collect();
            m.triangles.push([t[0], t[1], t[2]]);
        }
        m
    }

    /// The same mesh with a vertex of its own for every corner of every triangle: flat-shaded
    /// in viewers that compute normals from shared vertices.
    pub fn unshared(&self) -> Self {
        let mut m = RigidMesh::default();
        for t in &self.triangles {
            let k = t.map(|i| m.point(self.joints[i], self.points[i]));
            m.triangles.push(k);
        }
        m
    }
}
