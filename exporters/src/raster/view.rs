//! What one camera sees of a wing: world points projected through the DLT and the lens into the
//! raw image, and the wing's silhouette, shared by the overlays and by `synth`'s rendered footage.
//!
//! Pixel coordinates here are tiny-skia's: origin at the top-left corner of the image (not a pixel
//! centre), v down, so the first pixel's centre is at (0.5, 0.5). World points are in the capture's
//! frame and metres.
//!
//! It owns the projection into drawing coordinates but not the camera model: the DLT and the lens
//! are wingfit-core's `Camera`. It reads the `scene`'s surface, nothing of `interchange`.

use tiny_skia::{Path, PathBuilder};
use wingfit_core::V3;
use wingfit_core::capture::{Camera, ImageConvention};
use wingfit_core::capture::{decompose, to_corner_top_left};
use wingfit_core::wing::Pose;
use wingfit_core::wing::Rig;
use wingfit_core::wing::insertion;

use crate::scene::surface::{self, Vertex};
use crate::{Error, Result};

/// One camera's view of the world: its DLT, lens and image convention, and its image size.
pub struct View<'a> {
    /// The session camera: DLT coefficients, image convention and lens.
    pub camera: &'a Camera,
    /// The image's width and height, pixels.
    pub size: [u32; 2],
    /// Calibration units per metre (the DLT takes points in the calibration's units).
    units_per_metre: f64,
    /// The camera's centre and viewing axis (calibration units), from the decomposition of its DLT
    /// in a top-left image convention, where the camera frame is right-handed: a point is in front
    /// when it lies ahead along the axis. None for coefficients that are no perspective camera.
    front: Option<(V3, V3)>,
    /// Segments are cut into this many pieces, so that they bend as the lens bends them.
    pieces: usize,
}

impl<'a> View<'a> {
    /// The view of a camera whose DLT takes points in calibration units of `metres_per_unit`
    /// metres each. Err when the camera's image size is not known.
    pub fn new(camera: &'a Camera, metres_per_unit: f64) -> Result<View<'a>> {
        let size = camera.image_size.ok_or_else(|| {
            Error::Invalid(format!(
                "camera {}: its image size is not known",
                camera.name
            ))
        })?;
        let front = to_corner_top_left(&camera.dlt, camera.convention, size[1] as f64)
            .and_then(|d| decompose(&d).ok())
            .map(|d| (V3::from(d.centre), d.r().row(2).transpose()));
        Ok(View {
            camera,
            size,
            units_per_metre: 1.0 / metres_per_unit,
            front,
            pieces: if camera.distortion.is_some_and(|d| !d.is_identity()) {
                8
            } else {
                1
            },
        })
    }

    /// Where a world point lands in the raw image, in the camera's own image convention (the
    /// session's); None behind the camera, where the projection would wrap round.
    pub fn project_image(&self, p: V3) -> Option<[f64; 2]> {
        let x = p * self.units_per_metre;
        if let Some((c, axis)) = self.front
            && (x - c).dot(&axis) <= 0.0
        {
            return None;
        }
        Some(self.camera.project_raw([x.x, x.y, x.z]))
    }

    /// As `project_image`, in drawing coordinates.
    pub fn project(&self, p: V3) -> Option<(f32, f32)> {
        let uv = self.project_image(p)?;
        let h = self.size[1] as f64;
        let [u, v] = self
            .camera
            .convention
            .convert(uv, ImageConvention::default(), Some(h))?;
        Some(((u + 0.5) as f32, (v + 0.5) as f32))
    }

    /// A straight 3D segment as the lens images it.
    pub fn segment(&self, a: V3, b: V3, pb: &mut PathBuilder) {
        self.polyline(&[a, b], false, pb);
    }

    /// A closed 3D polygon.
    pub fn polygon(&self, pts: &[V3], pb: &mut PathBuilder) {
        self.polyline(pts, true, pb);
    }

    fn polyline(&self, pts: &[V3], closed: bool, pb: &mut PathBuilder) {
        let Some(&last) = pts.last() else {
            return;
        };
        let mut started = false;
        let mut edges: Vec<(V3, V3)> = pts.windows(2).map(|w| (w[0], w[1])).collect();
        if closed {
            edges.push((last, pts[0]));
        }
        let n = self.pieces;
        let ends = usize::from(!closed);
        for (i, (a, b)) in edges.iter().enumerate() {
            // Each edge contributes its start and inner points; an open line also its very end.
            let upto = if i + 1 == edges.len() {
                n - 1 + ends
            } else {
                n - 1
            };
            for k in 0..=upto {
                let p = a + (b - a) * (k as f64 / n as f64);
                match self.project(p) {
                    Some((x, y)) if started => pb.line_to(x, y),
                    Some((x, y)) => {
                        pb.move_to(x, y);
                        started = true;
                    }
                    // Behind the camera: the line breaks there.
                    None => started = false,
                }
            }
        }
        if closed && started {
            pb.close();
        }
    }
}

/// The wing of one frame, in world metres: the arm, and each feather from insertion to tip.
pub struct WingShape {
    /// The arm's joints.
    pub pose: Pose,
    /// Each feather's (insertion, tip), in the rig's order.
    pub feathers: Vec<(V3, V3)>,
}

impl WingShape {
    /// The wing of a pose and its fitted feather tips (the rig's order); the insertions are where
    /// the rig puts them on the pose's bones.
    pub fn new(rig: &Rig, pose: Pose, tips: &[V3]) -> WingShape {
        let feathers = rig
            .feathers
            .iter()
            .zip(tips)
            .map(|(f, t)| (insertion(&pose, f.bone, f.at), *t))
            .collect();
        WingShape { pose, feathers }
    }

    /// Where a point of the wing's surface is in this frame.
    pub fn point(&self, v: Vertex) -> V3 {
        let p = &self.pose;
        match v {
            Vertex::Shoulder => p.shoulder,
            Vertex::Elbow => p.elbow,
            Vertex::Wrist => p.wrist,
            Vertex::ManusTip => p.manus_tip,
            Vertex::Insertion(i) => self.feathers[i].0,
            Vertex::Tip(i) => self.feathers[i].1,
        }
    }

    /// The wing's surface (`surface::triangles`) placed in this frame.
    pub fn triangles(&self) -> Vec<[V3; 3]> {
        surface::triangles(self.feathers.len())
            .into_iter()
            .map(|t| t.map(|v| self.point(v)))
            .collect()
    }

    /// The silhouette: the union (nonzero fill, each triangle wound the same way on screen) of
    /// the surface's triangles, which stays whole when the wing turns edge-on.
    pub fn silhouette(&self, view: &View) -> Option<Path> {
        let mut pb = PathBuilder::new();
        for t in self.triangles() {
            let q: Option<Vec<(f32, f32)>> = t.iter().map(|p| view.project(*p)).collect();
            let Some(q) = q else { continue };
            // Wind every triangle the same way so that overlaps add rather than cancel.
            let cross =
                (q[1].0 - q[0].0) * (q[2].1 - q[0].1) - (q[1].1 - q[0].1) * (q[2].0 - q[0].0);
            let tri = if cross < 0.0 { [t[0], t[2], t[1]] } else { t };
            view.polygon(&tri, &mut pb);
        }
        pb.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wingfit_core::capture::{Distortion, Origin, PixelCenter};

    #[test]
    fn points_land_where_the_lens_puts_them_and_not_from_behind() {
        // The study's camera with its coefficients made for a bottom-left, 1-based image, as
        // DLTdv 5-7 and Argus make them.
        let mut cam = wingfit_core::synth::study_cameras().remove(0);
        let bl = ImageConvention {
            origin: Origin::BottomLeft,
            pixel_center: PixelCenter::One,
        };
        let flip = nalgebra::Matrix3::new(1.0, 0.0, 1.0, 0.0, -1.0, 1024.0, 0.0, 0.0, 1.0);
        cam.dlt =
            wingfit_core::capture::Dlt::from_matrix(&(flip * cam.dlt.matrix())).expect("a DLT");
        cam.convention = bl;
        let d = Distortion {
            fx: 1700.0,
            fy: 1700.0,
            cx: 600.0,
            cy: 500.0,
            k1: -0.3,
            k2: 0.1,
            p1: 0.002,
            p2: -0.001,
            k3: 0.0,
        };
        cam.distortion = Some(d);
        let view = View::new(&cam, 1.0).expect("sized");
        let p = V3::new(0.05, 0.02, 0.1);
        let (x, y) = view.project(p).expect("in front");
        let raw = d.distort(cam.dlt.project([p.x, p.y, p.z]));
        // Bottom-left, first centre at 1: u - 1 + 0.5 across, (H - 1) - (v - 1) + 0.5 down.
        assert!((x as f64 - (raw[0] - 0.5)).abs() < 1e-3);
        assert!((y as f64 - (1024.0 - raw[1] + 0.5)).abs() < 1e-3);
        // A point as far behind the camera as the bird is in front.
        let c = V3::from(
            wingfit_core::capture::decompose(&cam.dlt)
                .expect("a camera")
                .centre,
        );
        assert!(view.project(c + (c - p)).is_none());
    }
}
