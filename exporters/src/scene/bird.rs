//! The full bird: from a one-wing fit (`--bilateral mirror`), the other wing as the mirror image
//! of the fitted one in the body's sagittal plane, in phase; from a fit of both wings
//! (`--bilateral fitted`), the other wing's own fit, mirrored only in the frames it lacks; and a
//! tail and body on the body bone. What is not measured says so (`Joint::estimated`,
//! `FullBird::mirrored_frames`), and the exports flag it.
//!
//! The sagittal plane is the body's midline: through the body reference shifted along the body's
//! left axis by `midline_left` (the hip marker's mean place on the body when the capture has one,
//! else the rig's shoulder-from-hip offset), with the left axis as its normal.
//!
//! A reflection is not a rotation: a mirrored bone keeps its +Y along the mirrored bone and its +Z
//! dorsal, and its +X is the mirrored +X reversed, so its frame stays right-handed (Blender's
//! `.L`/`.R` convention, in which mirrored bones have opposite rolls).
//!
//! It owns the added joints and their poses; the fitted wing is `skeleton`'s, the meshes `rigid`'s.

use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use wingfit_core::V3;
use wingfit_core::wing::BoneName;

use crate::scene::fitdir::FitDir;
use crate::scene::skeleton::{FullBird, HUMERUS, Iso, Joint, MANUS, ROOT, Skeleton, side_suffix};

/// The tail's length over the arm's (humerus, forearm and manus), for a rig without a `[tail]`.
/// A passerine's tail is about as long as its arm bones (red-winged blackbird: tail about 90 mm,
/// arm 80 mm); nothing measures it here, so it is drawn a little short rather than a little long.
const TAIL_OVER_ARM: f64 = 0.8;

/// The reflection in the plane through `o` with unit normal `n`, of a joint's global transform.
fn reflect(g: &Iso, o: V3, n: V3) -> Iso {
    let m = Matrix3::identity() - 2.0 * n * n.transpose();
    let t = g.translation.vector;
    let t = t - 2.0 * (t - o).dot(&n) * n;
    let r = m
        * g.rotation.to_rotation_matrix().matrix()
        * Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0));
    Iso::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    )
}

/// The midline's place on the body's left axis relative to the body reference, and its source:
/// the hip marker's mean place on the body, else the fitted shoulder's (`shoulder_left`, from the
/// rest pose) moved towards the body by the rig's shoulder-from-hip offset.
fn midline(fit: &FitDir, sk: &Skeleton, shoulder_left: f64) -> (f64, &'static str) {
    let (pos, _) = fit.markers.series("hip");
    let (mut sum, mut n) = (0.0, 0usize);
    for (k, p) in pos.iter().enumerate() {
        if let (Some(p), Some(_)) = (p, sk.frames.get(k).and_then(Option::as_ref)) {
            sum += fit.body[k].to_body(p).y;
            n += 1;
        }
    }
    if n > 0 {
        return (sum / n as f64, "hip marker");
    }
    // The wing's shoulder sits off the midline towards its side by the rig's offset.
    let off = fit.rig.shoulder_from_hip[1].abs();
    (
        shoulder_left - fit.side.lateral_sign() * off,
        "rig shoulder_from_hip",
    )
}

/// The sagittal plane of one frame: a point on it and its unit normal (the body's left axis), in
/// the skeleton's axes, from the body bone's global transform (+X right).
fn plane(body: &Iso, midline_left: f64) -> (V3, V3) {
    let left = -(body.rotation * V3::x());
    (body.translation.vector + left * midline_left, left)
}

/// The skeleton with the other wing, mirrored, and a tail: the full bird (`Skeleton::bird` says
/// what was added).
pub fn full_bird(fit: &FitDir, sk: Skeleton) -> Skeleton {
    with_other_wing(fit, sk, None)
}

/// The full bird with the other wing from its own fit (`other`, the skeleton of
/// `FitDir::other_wing`, built in the same axes), mirrored only in frames its fit did not
/// place. Err when the two skeletons do not match joint for joint (not one rig).
pub fn with_fitted_wing(fit: &FitDir, sk: Skeleton, other: &Skeleton) -> crate::Result<Skeleton> {
    let same = other.joints.len() == sk.joints.len()
        && other.frames.len() == sk.frames.len()
        && other
            .joints
            .iter()
            .zip(&sk.joints)
            .all(|(a, b)| a.bone == b.bone && a.parent == b.parent);
    if !same {
        return Err(crate::Error::Invalid(format!(
            "{}: the other wing's fit is not of the same rig and take, joint for joint",
            fit.path.display()
        )));
    }
    Ok(with_other_wing(fit, sk, Some(other)))
}

fn with_other_wing(fit: &FitDir, mut sk: Skeleton, fitted: Option<&Skeleton>) -> Skeleton {
    // The shoulder at rest in the body bone's frame (+X right, +Y forward, +Z up).
    let shoulder =
        sk.bind[ROOT].inverse_transform_point(&sk.bind[HUMERUS].translation.vector.into());
    let (midline_left, midline_from) = midline(fit, &sk, -shoulder.x);
    // The body and tail, drawn from the arm's length: the shoulder at the front of the body.
    let arm: f64 = sk.joints[HUMERUS..=MANUS].iter().map(|j| j.length).sum();
    // +X is the bird's right, so the midline, at `midline_left` on the left axis, is at -that.
    let body_centre = V3::new(
        -midline_left,
        shoulder.y - 0.35 * arm,
        shoulder.z - 0.12 * arm,
    );
    let body_radii = V3::new(0.22 * arm, 0.6 * arm, 0.22 * arm);
    // The rig's body is its bird's: it grows with the fitted arm over the rig's, as the
    // feathers do when no feather tip is marked.
    let rig_arm: f64 = BoneName::ALL
        .iter()
        .map(|&b| fit.rig.bones.get(b).length)
        .sum();
    let n_wing = sk.joints.len();
    let mut bird = FullBird {
        midline_left,
        midline_from,
        first_mirrored: n_wing,
        tail: 2 * n_wing - 1,
        body_centre,
        body_radii,
        body_origin: V3::new(-midline_left, shoulder.y, shoulder.z),
        body_scale: arm / rig_arm,
        other_wing: if fitted.is_some() {
            "fitted"
        } else {
            "mirrored"
        },
        mirrored_frames: Vec::new(),
    };
    let other = fit.side.mirrored();
    for j in 1..n_wing {
        // A fitted wing keeps its own lengths; a mirrored one its twin's.
        let own = fitted.map_or(&sk.joints[j], |o| &o.joints[j]).clone();
        sk.joints.push(Joint {
            name: format!("{}{}", own.bone, side_suffix(other)),
            parent: own.parent.map(|p| bird.mirror_of(p)),
            estimated: fitted.is_none().then_some("mirrored"),
            ..own
        });
    }
    let (tail_head, tail_length) = match &fit.rig.tail {
        Some(t) => (
            bird.body_point(V3::from(t.root)),
            bird.body_scale * t.length,
        ),
        None => (
            body_centre + V3::new(0.0, -0.9 * body_radii.y, 0.3 * body_radii.z),
            TAIL_OVER_ARM * arm,
        ),
    };
    sk.joints.push(Joint {
        name: "tail".into(),
        bone: "tail".into(),
        parent: Some(ROOT),
        feather: false,
        length: tail_length,
        radius: 0.0,
        estimated: Some("drawn"),
    });
    // The tail points straight back from the body, dorsal up: in the body bone's frame its +Y is
    // the body's -Y, so a half turn about +Z.
    let tail_local = Iso::from_parts(
        Translation3::from(tail_head),
        UnitQuaternion::from_axis_angle(&V3::z_axis(), std::f64::consts::PI),
    );
    // The other wing's pose in one frame: its own fit's globals (in the same axes) when it has
    // them, else the mirror image of this wing.
    let grow = |g: &mut Vec<Iso>, own: Option<&Vec<Iso>>| {
        match own {
            Some(o) => g.extend_from_slice(&o[1..n_wing]),
            None => {
                let (o, n) = plane(&g[ROOT], midline_left);
                for j in 1..n_wing {
                    let r = reflect(&g[j], o, n);
                    g.push(r);
                }
            }
        }
        g.push(g[ROOT] * tail_local);
    };
    // At rest the other wing keeps its own rest pose, moved onto this body bone with its shoulder
    // where that shoulder sits on this body on average (each fit's body reference is its own,
    // so its own rest shoulder would sit on this one's).
    let rest = fitted.map(|o| {
        let to_here = sk.bind[ROOT] * o.bind[ROOT].inverse();
        let moved: Vec<Iso> = o.bind.iter().map(|b| to_here * b).collect();
        let shift = other_rest_shoulder(fit, sk.axes)
            .map_or(V3::zeros(), |want| want - moved[HUMERUS].translation.vector);
        moved
            .iter()
            .map(|b| Translation3::from(shift) * b)
            .collect::<Vec<Iso>>()
    });
    grow(&mut sk.bind, rest.as_ref());
    let mut mirrored_frames = Vec::new();
    for (k, g) in sk.frames.iter_mut().enumerate() {
        let Some(g) = g else { continue };
        let own = fitted.and_then(|o| o.frames[k].as_ref());
        if fitted.is_some() && own.is_none() {
            mirrored_frames.push(k);
        }
        grow(g, own);
    }
    bird.mirrored_frames = mirrored_frames;
    debug_assert_eq!(sk.joints.len() - 1, bird.tail);
    sk.bird = Some(bird);
    sk
}

/// The other wing's shoulder at rest in the skeleton's `axes`: its mean place in this fit's body
/// frame over the frames both fits pose (the rest pose's body is at the origin on the capture's
/// axes); None when there is no such frame.
fn other_rest_shoulder(fit: &FitDir, axes: crate::scene::skeleton::Axes) -> Option<V3> {
    let other = fit.other_wing.as_deref()?;
    let (mut sum, mut n) = (V3::zeros(), 0usize);
    for (k, (mine, theirs)) in fit.joints.iter().zip(&other.joints).enumerate() {
        if let (Some(_), Some(p)) = (mine, theirs) {
            sum += fit.body[k].to_body(&p.shoulder);
            n += 1;
        }
    }
    (n > 0).then(|| axes.convert(sum / n as f64))
}

impl FullBird {
    /// The joint that mirrors joint `j` of the fitted wing (`j` itself for the body).
    pub fn mirror_of(&self, j: usize) -> usize {
        if j == ROOT {
            ROOT
        } else {
            self.first_mirrored + j - 1
        }
    }

    /// Whether joint `j` is one of the other wing's (mirrored or fitted).
    pub fn is_other_wing(&self, j: usize) -> bool {
        (self.first_mirrored..self.tail).contains(&j)
    }
}
