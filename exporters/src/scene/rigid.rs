//! Meshes bound rigidly to the skeleton (each vertex follows one joint with weight 1), in the bind
//! pose's world frame: the bone and feather rods, the wing's surface and the study's marker mesh.
//! glTF and USD write the same meshes from here.
//! It owns the binding only: the meshes come from `mesh` (through the fit directory) and
//! `surface`, the poses from `skeleton`, and it imports neither `interchange` nor `raster`.

use nalgebra::Point3;
use wingfit_core::V3;
use wingfit_core::wing::{Side, marker_mesh};

use crate::scene::fitdir::FitDir;
use crate::scene::skeleton::{self, ROOT, Skeleton};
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
        // Joints without a rod radius (the body, the full bird's tail) draw none: `bird_body`
        // draws them.
        for (j, joint) in sk
            .joints
            .iter()
            .enumerate()
            .filter(|(_, jt)| which(jt) && jt.radius > 0.0)
        {
            let Some(e) = fit
                .meshes
                .for_joint(joint.length, joint.radius, joint.feather)
            else {
                continue;
            };
            // The meshes are a right wing's: a left wing's element (fitted, or the full bird's
            // other wing, mirrored or fitted) is their mirror image in its own YZ plane.
            let other = sk.bird.as_ref().is_some_and(|b| b.is_other_wing(j));
            let left = (fit.side == Side::Left) != other;
            let e = if left { e.mirrored_x() } else { e };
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
    /// that meet at it; `wing` maps the fitted wing's joints to the wing drawn
    /// (`skeleton::surface_vertex`).
    pub fn surface(fit: &FitDir, sk: &Skeleton, wing: impl Fn(usize) -> usize + Copy) -> Self {
        let mut m = RigidMesh::default();
        let mut seen: Vec<(Vertex, usize)> = Vec::new();
        for tri in surface::triangles(fit.rig.feathers.len()) {
            let t = tri.map(|v| {
                if let Some(&(_, k)) = seen.iter().find(|(x, _)| *x == v) {
                    return k;
                }
                let (j, local) = skeleton::surface_vertex(sk, v, wing);
                let k = m.point(j, sk.bind[j].transform_point(&Point3::from(local)).coords);
                seen.push((v, k));
                k
            });
            m.triangles.push(t);
        }
        m
    }

    /// The wing's surface, and the other wing's when the skeleton is the full bird (on its own
    /// joints, mirrored or fitted, its triangles wound the other way, as a mirror image turns
    /// them).
    pub fn surfaces(fit: &FitDir, sk: &Skeleton) -> Self {
        let mut m = RigidMesh::surface(fit, sk, |j| j);
        if let Some(bird) = &sk.bird {
            let other = RigidMesh::surface(fit, sk, |j| bird.mirror_of(j));
            let n = m.points.len();
            m.points.extend(other.points);
            m.joints.extend(other.joints);
            m.triangles.extend(
                other
                    .triangles
                    .iter()
                    .map(|t| [t[0] + n, t[2] + n, t[1] + n]),
            );
        }
        m
    }

    /// The full bird's body (the rig's body mesh, else an ellipsoid, on the body bone) and tail
    /// (a flat fan on the tail bone); empty for the wing alone. Drawn, not measured: sized from
    /// the arm.
    pub fn bird_body(fit: &FitDir, sk: &Skeleton) -> Self {
        let mut m = RigidMesh::default();
        let Some(bird) = &sk.bird else {
            return m;
        };
        match &fit.meshes.body {
            Some(body) => {
                for p in &body.positions {
                    let local = bird.body_point(*p);
                    m.point(ROOT, (sk.bind[ROOT] * Point3::from(local)).coords);
                }
                m.triangles
                    .extend(body.triangles.iter().map(|t| t.map(|i| i as usize)));
            }
            None => m.ellipsoid(sk, bird),
        }
        m.tail_fan(sk, bird);
        m
    }

    /// A UV ellipsoid on the body bone, from `bird`'s centre and semi-axes.
    fn ellipsoid(&mut self, sk: &Skeleton, bird: &skeleton::FullBird) {
        let m = self;
        // A UV ellipsoid: rings from the tail end (-Y) to the head end (+Y).
        let (rings, around) = (10usize, 16usize);
        let (c, r) = (bird.body_centre, bird.body_radii);
        let back = m.point(
            ROOT,
            (sk.bind[ROOT] * Point3::from(c - V3::new(0.0, r.y, 0.0))).coords,
        );
        let mut ring_start = Vec::with_capacity(rings - 1);
        for i in 1..rings {
            let a = std::f64::consts::PI * i as f64 / rings as f64;
            ring_start.push(m.points.len());
            for k in 0..around {
                let b = std::f64::consts::TAU * k as f64 / around as f64;
                let local = c + V3::new(
                    r.x * a.sin() * b.cos(),
                    -r.y * a.cos(),
                    r.z * a.sin() * b.sin(),
                );
                m.point(ROOT, (sk.bind[ROOT] * Point3::from(local)).coords);
            }
        }
        let front = m.point(
            ROOT,
            (sk.bind[ROOT] * Point3::from(c + V3::new(0.0, r.y, 0.0))).coords,
        );
        let at = |ring: usize, k: usize| ring_start[ring] + k % around;
        for k in 0..around {
            m.triangles.push([back, at(0, k + 1), at(0, k)]);
            m.triangles
                .push([front, at(rings - 2, k), at(rings - 2, k + 1)]);
        }
        for i in 0..rings - 2 {
            for k in 0..around {
                m.triangles.push([at(i, k), at(i, k + 1), at(i + 1, k + 1)]);
                m.triangles.push([at(i, k), at(i + 1, k + 1), at(i + 1, k)]);
            }
        }
    }

    /// The tail: a fan 40 degrees wide along the tail bone's +Y, in its XY plane.
    fn tail_fan(&mut self, sk: &Skeleton, bird: &skeleton::FullBird) {
        let m = self;
        let t = bird.tail;
        let length = sk.joints[t].length;
        let head = m.point(t, (sk.bind[t] * Point3::origin()).coords);
        let rim: Vec<usize> = (0..=8)
            .map(|k| {
                let a = (-20.0 + 40.0 * k as f64 / 8.0_f64).to_radians();
                let local = V3::new(length * a.sin(), length * a.cos(), 0.0);
                m.point(t, (sk.bind[t] * Point3::from(local)).coords)
            })
            .collect();
        for w in rim.windows(2) {
            m.triangles.push([head, w[1], w[0]]);
        }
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
