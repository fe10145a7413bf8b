//! The animation clip to export: which frames, at what rate, with how many keyframes. A clip is a
//! list of channels (one joint's local translation or rotation, or one marker's position), each
//! with its own key times, so that keyframe reduction can keep different keys per channel.
//!
//! - `fps`: resample the fitted frames at another rate (linear in position, spherical in rotation,
//!   as glTF's LINEAR interpolation plays them back).
//! - `max_error`: the fewest keys per skeleton channel whose curve, as a player interpolates it,
//!   stays within the bound of every full-rate sample: millimetres for positions, degrees for
//!   rotations (`reduce`). Marker channels are measured data and keep every sample.
//! - `looping`: one wingbeat, start to end, with the drift between its first and last pose spread
//!   linearly over the cycle so that the last key equals the first.
//!
//! It owns which keys are kept and when; the poses are the `scene` skeleton's. Only `gltf` uses
//! it, and it imports nothing of `raster`.

use glam::DQuat;
use nalgebra::{Quaternion, UnitQuaternion};
use wingfit_core::V3;

pub use crate::interchange::channel::{Channel, Tangents, Target, Values};
use crate::interchange::reduce;
pub use crate::interchange::reduce::Interpolation;
use crate::scene::skeleton::{ROOT, Skeleton};

/// What to export of a take: its key rate, speed, keyframe reduction, one looping wingbeat, and
/// whether the markers and cameras come along. The default is the whole take, keyed on every
/// fitted frame at the capture rate.
#[derive(Debug, Clone, Copy, Default)]
pub struct ClipOptions {
    /// Keys per second of the clip's own time (after `time_scale`).
    pub fps: Option<f64>,
    /// Slow motion: the clip lasts this many times the capture (1 when `None`).
    pub time_scale: Option<f64>,
    /// Keyframe reduction's bound: millimetres for positions and degrees for rotations, against
    /// every full-rate sample. None keeps every key.
    pub max_error: Option<f64>,
    /// How reduced channels are played between keys: LINEAR, or CUBICSPLINE where it is smaller.
    pub interpolation: Interpolation,
    /// (first frame, last frame) of the wingbeat to loop, capture frames, both included; the
    /// clip's time 0 is the first.
    pub looping: Option<(usize, usize)>,
    /// Only the wing (skeleton and its meshes): no markers, marker mesh or cameras.
    pub clip_only: bool,
    /// Root motion removed: the root's travel (the straight line fitted to its path) is taken
    /// out of the root and the markers, so that the bird beats its wings in place, its bob kept.
    pub in_place: bool,
}

fn dquat(q: &UnitQuaternion<f64>) -> DQuat {
    let c = q.coords;
    DQuat::from_xyzw(c.x, c.y, c.z, c.w)
}

fn unit_quaternion(q: DQuat) -> UnitQuaternion<f64> {
    UnitQuaternion::new_unchecked(Quaternion::new(q.w, q.x, q.y, q.z))
}

/// glam's slerp, which takes the short way round, as glTF players do.
fn slerp(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>, s: f64) -> UnitQuaternion<f64> {
    unit_quaternion(dquat(a).slerp(dquat(b), s))
}

/// Value of a channel at time t, interpolated as a LINEAR glTF sampler plays it.
fn sample(times: &[f64], v: &Values, t: f64) -> Values {
    let i = times
        .partition_point(|&x| x <= t)
        .clamp(1, times.len().max(2) - 1);
    let (a, b) = (i - 1, i.min(times.len() - 1));
    let s = if times[b] > times[a] {
        ((t - times[a]) / (times[b] - times[a])).clamp(0.0, 1.0)
    } else {
        0.0
    };
    match v {
        Values::Translation(p) => Values::Translation(vec![p[a] + (p[b] - p[a]) * s]),
        Values::Rotation(q) => Values::Rotation(vec![slerp(&q[a], &q[b], s)]),
    }
}

/// Builds the clip's channels from the skeleton's fitted frames and the markers: per joint a
/// translation and a rotation channel (relative to its parent), then one translation channel per
/// marker that is present in the clip. `markers` are tracks over the take's frames in the
/// skeleton's axes (None where absent) and `fps` the capture rate; keys fall on fitted frames
/// (markers: on frames where present) unless `opts.fps` resamples. A joint channel that never
/// changes has one key.
pub fn channels(
    sk: &Skeleton,
    markers: &[Vec<Option<V3>>],
    fps: f64,
    opts: &ClipOptions,
) -> Vec<Channel> {
    let mut out = Vec::new();
    for_each_channel(sk, markers, fps, opts, |c| out.push(c));
    out
}

/// `channels`, each handed to `f` as soon as it is made, in the same order: a long take's
/// channels together are hundreds of MB, and a writer needs one at a time. Only `--in-place`,
/// whose travel comes from the root's channel and is taken out of the markers' too, makes them
/// all first.
pub fn for_each_channel(
    sk: &Skeleton,
    markers: &[Vec<Option<V3>>],
    fps: f64,
    opts: &ClipOptions,
    mut f: impl FnMut(Channel),
) {
    let frames: Vec<usize> = (0..sk.frames.len())
        .filter(|&f| sk.frames[f].is_some() && opts.looping.is_none_or(|(a, b)| f >= a && f <= b))
        .collect();
    let t0 = opts.looping.map_or(0.0, |(a, _)| a as f64 / fps);
    let times: Vec<f64> = frames.iter().map(|&f| f as f64 / fps - t0).collect();
    let joints = (0..sk.joints.len()).flat_map(|j| joint_channels(sk, j, &frames, &times));
    let marker_channels = markers.iter().enumerate().filter_map(|(m, track)| {
        let present: Vec<usize> = (0..track.len())
            .filter(|&f| track[f].is_some() && opts.looping.is_none_or(|(a, b)| f >= a && f <= b))
            .collect();
        (!present.is_empty()).then(|| Channel {
            target: Target::Marker(m),
            times: present.iter().map(|&f| f as f64 / fps - t0).collect(),
            values: Values::Translation(present.iter().filter_map(|&f| track[f]).collect()),
            tangents: None,
            short: false,
        })
    });
    let all = joints.chain(marker_channels);
    if opts.in_place {
        let mut out: Vec<Channel> = all.collect();
        remove_travel(&mut out);
        for mut c in out {
            finish(&mut c, opts);
            f(c);
        }
    } else {
        for mut c in all {
            finish(&mut c, opts);
            f(c);
        }
    }
}

/// A channel's own steps, after the travel is out: the loop closed, the time scaled, the rate
/// resampled, a constant joint channel cut to one key, a joint channel reduced.
fn finish(c: &mut Channel, opts: &ClipOptions) {
    if opts.looping.is_some() {
        close_loop(c);
    }
    if let Some(k) = opts.time_scale {
        c.times.iter_mut().for_each(|t| *t *= k);
    }
    if let Some(rate) = opts.fps {
        resample(c, rate, opts.looping.is_some());
    }
    if !matches!(c.target, Target::Joint(_)) {
        return;
    }
    // A joint channel that never changes (a child's offset along its parent bone) needs one key:
    // lossless, so it is always done.
    let constant = match &c.values {
        Values::Translation(p) => p.iter().all(|x| (x - p[0]).norm() < 1e-9),
        Values::Rotation(q) => q.iter().all(|x| x.angle_to(&q[0]) < 1e-9),
    };
    if constant && c.times.len() > 1 {
        c.values = c.values.pick(&[0]);
        c.times.truncate(1);
    }
    // Markers are measured data: they keep every sample; only the fitted skeleton is reduced.
    // (Reduced within 0.5 mm, the markers of a 2,000-frame take, reconstructed from points
    // digitised with 0.5 px of noise, kept 71% of their keys and, with their own key times
    // instead of the take's shared ones, were 5% smaller: not worth a measured sample.)
    if let Some(tol) = opts.max_error {
        reduce::reduce(c, tol, opts.interpolation);
    }
}

/// Takes the root's travel out of every translation that is on the capture's axes (the root's,
/// and the markers'): the least-squares line through the root's keyed positions, v (t - t0), is
/// subtracted at each key's time t, so the root stays where it began, give or take its bob.
fn remove_travel(channels: &mut [Channel]) {
    let Some(root) = channels
        .iter()
        .find(|c| c.target == Target::Joint(ROOT) && matches!(c.values, Values::Translation(_)))
    else {
        return;
    };
    let Values::Translation(p) = &root.values else {
        return;
    };
    let n = p.len() as f64;
    if p.len() < 2 {
        return;
    }
    let t0 = root.times[0];
    let tm = root.times.iter().sum::<f64>() / n;
    let pm = p.iter().sum::<V3>() / n;
    let stt: f64 = root.times.iter().map(|t| (t - tm) * (t - tm)).sum();
    let v = root
        .times
        .iter()
        .zip(p)
        .map(|(t, x)| (x - pm) * (t - tm))
        .sum::<V3>()
        / stt.max(f64::MIN_POSITIVE);
    for c in channels.iter_mut() {
        let on_capture_axes = matches!(c.target, Target::Marker(_) | Target::Joint(ROOT));
        if let (true, Values::Translation(x)) = (on_capture_axes, &mut c.values) {
            for (x, t) in x.iter_mut().zip(&c.times) {
                *x -= v * (t - t0);
            }
        }
    }
}

/// Joint j's translation and rotation channels relative to its parent, keyed on `frames` (fitted
/// frames of the skeleton) at `times`.
fn joint_channels(sk: &Skeleton, j: usize, frames: &[usize], times: &[f64]) -> [Channel; 2] {
    let locals: Vec<_> = frames
        .iter()
        .filter_map(|&f| sk.frames[f].as_ref().map(|g| sk.local(g, j)))
        .collect();
    // Each key in the hemisphere of the one before: q and -q are one rotation, but a player
    // or an importer that interpolates the components (Blender's f-curves) swings through
    // every orientation between them.
    let mut rotations: Vec<UnitQuaternion<f64>> = locals.iter().map(|l| l.rotation).collect();
    for i in 1..rotations.len() {
        if rotations[i].coords.dot(&rotations[i - 1].coords) < 0.0 {
            rotations[i] = UnitQuaternion::new_unchecked(-rotations[i].into_inner());
        }
    }
    [
        Channel {
            target: Target::Joint(j),
            times: times.to_vec(),
            values: Values::Translation(locals.iter().map(|l| l.translation.vector).collect()),
            tangents: None,
            short: false,
        },
        Channel {
            target: Target::Joint(j),
            times: times.to_vec(),
            values: Values::Rotation(rotations),
            tangents: None,
            short: false,
        },
    ]
}

/// Spreads the difference between the last and the first value over the cycle.
fn close_loop(c: &mut Channel) {
    let n = c.times.len();
    if n < 2 {
        return;
    }
    let (t0, t1) = (c.times[0], c.times[n - 1]);
    let s = |t: f64| if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    match &mut c.values {
        Values::Translation(p) => {
            let drift = p[n - 1] - p[0];
            for (i, v) in p.iter_mut().enumerate() {
                *v -= drift * s(c.times[i]);
            }
        }
        Values::Rotation(q) => {
            // The drift the short way round; a cycle whose keys came back to -q0 (one rotation,
            // the other sign) ends on -q0, and its last key is turned to q0's sign so that the
            // loop closes to the component.
            let (first, last) = (dquat(&q[0]), dquat(&q[n - 1]));
            let last = if first.dot(last) < 0.0 { -last } else { last };
            let drift = first * last.inverse();
            for (i, v) in q.iter_mut().enumerate() {
                *v = unit_quaternion(DQuat::IDENTITY.slerp(drift, s(c.times[i])) * dquat(v));
            }
            if q[0].coords.dot(&q[n - 1].coords) < 0.0 {
                q[n - 1] = UnitQuaternion::new_unchecked(-q[n - 1].into_inner());
            }
        }
    }
}

/// Keys at `rate` per second over the channel's span. A loop gets a whole number of intervals
/// (the rate nearest `rate` that fits), so that its last key is its period's end and the clip
/// closes exactly; a take keeps the rate, and its last key, at or just past the last sample,
/// holds the last pose, so that no tail is dropped.
fn resample(c: &mut Channel, rate: f64, looping: bool) {
    let (Some(&a), Some(&b)) = (c.times.first(), c.times.last()) else {
        return;
    };
    let times: Vec<f64> = if looping {
        let n = (((b - a) * rate).round() as usize).max(1);
        (0..=n).map(|k| a + (b - a) * k as f64 / n as f64).collect()
    } else {
        let n = ((b - a) * rate - 1e-9).ceil().max(0.0) as usize + 1;
        (0..n).map(|k| a + k as f64 / rate).collect()
    };
    let at = |t: f64| t.min(b);
    let values = match &c.values {
        Values::Translation(_) => Values::Translation(
            times
                .iter()
                .map(|&t| match sample(&c.times, &c.values, at(t)) {
                    Values::Translation(v) => v[0],
                    _ => V3::zeros(),
                })
                .collect(),
        ),
        Values::Rotation(_) => Values::Rotation(
            times
                .iter()
                .map(|&t| match sample(&c.times, &c.values, at(t)) {
                    Values::Rotation(v) => v[0],
                    _ => UnitQuaternion::from_quaternion(Quaternion::identity()),
                })
                .collect(),
        ),
    };
    c.times = times;
    c.values = values;
}
