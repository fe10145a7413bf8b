//! The wing: its rig, the capture's markers by landmark, the body frame, bone lengths, the pose
//! solvers, the feathers on the interremigial curve, kinematics and the study's marker mesh, and the
//! fit that runs them in order (`fit`). Solvers and parts import `markers`, never `fit`.

pub mod body;
pub mod bones;
pub mod carry;
pub mod chain;
pub mod feathers;
pub mod fit;
pub mod kinematics;
pub mod lsq;
pub mod marker_mesh;
pub mod markers;
pub mod nurbs;
pub mod pose;
pub mod residuals;
pub mod rig;
pub mod shoulder;

/// The fewest frames a statistic over time is taken from: a bone length, a body line, a shoulder
/// centre. Fewer is not a measurement.
pub const MIN_FRAMES: usize = 10;
