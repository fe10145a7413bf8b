//! The wing: its rig, the capture's markers by landmark, the body frame, bone lengths, the pose
//! solvers, the feathers on the interremigial curve, kinematics and the study's marker mesh, and the
//! fit that runs them in order (`fit`). Solvers and parts import `markers`, never `fit`.
//! Outside `wing` its files import only `capture` (tracks, the spline basis), `band`, `error`,
//! `formats` (in `fit` and `rig`) and `session` (in `fit`); never `synth` or `pipeline`.
//!
//! Its files are private: the wing's types and functions are re-exported here, so a caller writes
//! `wingfit_core::wing::{Rig, fit, FitOptions}`. The landmark names (`landmark`) and the study's
//! marker mesh (`marker_mesh`) stay namespaces of their own.

pub(crate) mod body;
pub(crate) mod bones;
pub(crate) mod carry;
pub(crate) mod chain;
pub(crate) mod facing;
pub(crate) mod feathers;
pub(crate) mod fit;
pub(crate) mod kinematics;
pub mod landmark;
pub(crate) mod lsq;
pub mod marker_mesh;
pub(crate) mod markers;
pub(crate) mod nurbs;
pub(crate) mod outliers;
pub(crate) mod pose;
pub(crate) mod residuals;
pub(crate) mod rig;
pub(crate) mod shoulder;
pub(crate) mod wingbeat;

pub use body::{BodyFrame, BodyPose};
pub use bones::{BoneReport, BoneStats, MarkerReliability, UNSTABLE_SPREAD, bone_lengths};
pub use carry::carry;
pub use chain::{Arm, mirror};
pub use facing::{Facing, disagreement};
pub use feathers::{FeatherPlan, control_points, feather_tips, insertion};
pub use fit::{
    FeatherLength, FitOptions, FitResult, JointCounts, MarkerCoverage, Report, Unfitted, fit,
};
pub use kinematics::{Angles, angles};
pub use lsq::{LsqFit, LsqOptions, solve_lsq};
pub use markers::Markers;
pub use nurbs::{Measured, Nurbs};
pub use outliers::{Outlier, impossible_samples};
pub use pose::{
    Chain, FramePose, JOINTS, JointStatus, NOT_DIGITISED, Pose, ShoulderModel, SwivelSource,
    bone_frame, chain_of, correct_offsets, dorsal, fit_sphere, forward, hold_manus,
    marker_position, residuals, shoulder_at, solve_analytic,
};
pub use residuals::{Distances, MarkerResidual, WARN_MARGIN_M, marker_residuals};
pub use rig::{
    Bone, BoneName, Bones, Curve, CurveKind, Feather, Limits, Marker, Meshes, Offset, Placement,
    Rig, SHOULDER_POINT, Side, Tail,
};
pub use shoulder::{ShoulderCheck, ShoulderOffset, shoulder_model, shoulder_offset};
pub use wingbeat::{
    AngleCycle, CycleStatistics, PHASE_STEPS, Wingbeat, WingbeatSummary, cycle_statistics,
    wingbeats,
};

/// The fewest frames a statistic over time is taken from: a bone length, a body line, a shoulder
/// centre. Fewer is not a measurement.
pub const MIN_FRAMES: usize = 10;
