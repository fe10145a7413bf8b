//! An animation channel: one joint's local translation or rotation, or one marker's position,
//! with its own key times and values (and CUBICSPLINE tangents when it has them). It holds data
//! only, so that `clip`, which makes the channels, and `reduce`, which thins them, share it
//! without importing each other.

use nalgebra::{UnitQuaternion, Vector4};
use wingfit_core::V3;

/// A channel's keyed values, one per key time.
#[derive(Debug, Clone)]
pub enum Values {
    /// Positions, metres, in the skeleton's axes: a joint's translation relative to its parent,
    /// or a marker's position.
    Translation(Vec<V3>),
    /// A joint's rotation relative to its parent, each key in the hemisphere of the one before.
    Rotation(Vec<UnitQuaternion<f64>>),
}

impl Values {
    /// The values at the keys `keep` (indices of keys).
    pub fn pick(&self, keep: &[usize]) -> Values {
        match self {
            Values::Translation(v) => Values::Translation(keep.iter().map(|&i| v[i]).collect()),
            Values::Rotation(v) => Values::Rotation(keep.iter().map(|&i| v[i]).collect()),
        }
    }
}

/// One animated property of one joint or marker, with its own key times.
#[derive(Debug, Clone)]
pub struct Channel {
    /// The joint or marker it animates.
    pub target: Target,
    /// Key times, seconds of the clip's own time (after `time_scale`), increasing.
    pub times: Vec<f64>,
    /// The values at `times`, as many.
    pub values: Values,
    /// CUBICSPLINE in- and out-tangents per key, as many; None: LINEAR.
    pub tangents: Option<Tangents>,
    /// Rotation keys to be stored as normalized 16-bit integers: their values are already on
    /// that grid (keyframe reduction checked its bound on them).
    pub short: bool,
}

/// A cubic channel's tangents, per second of the clip's time (a player multiplies them by the
/// key interval); the first in-tangent and the last out-tangent are unused.
#[derive(Debug, Clone)]
pub enum Tangents {
    /// Metres per second.
    Translation {
        /// Each key's in-tangent.
        ins: Vec<V3>,
        /// Each key's out-tangent.
        outs: Vec<V3>,
    },
    /// Quaternion components (x, y, z, w) per second.
    Rotation {
        /// Each key's in-tangent.
        ins: Vec<Vector4<f64>>,
        /// Each key's out-tangent.
        outs: Vec<Vector4<f64>>,
    },
}

/// What a channel animates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// A skeleton joint, by its index in `Skeleton::joints`.
    Joint(usize),
    /// A marker, by its index in the marker tracks given to `channels`.
    Marker(usize),
}
