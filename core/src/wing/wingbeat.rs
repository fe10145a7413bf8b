//! Wingbeats: their timing (a downstroke is the wrist moving down relative to the moving body
//! reference; a cycle runs from one top of the wrist path to the next top), and the study's
//! statistics over them: each joint angle over the cycle-normalised wingbeat (its mean and
//! spread), its range of motion, its peak angular rate, and the phase of its extremes relative
//! to the wrist's top. It owns these definitions and works on the wrist's height and the fitted
//! angles; it imports neither `fit` nor `markers`.
//!
//! Phase runs 0..1 from the top of the wrist path (a cycle's `start_frame`) to the next top
//! (`end_frame`). A cycle counts for an angle only when the angle is finite at every frame from
//! its start to its end: an interpolated gap would make a range of motion or a rate up.

use serde::Serialize;

use crate::wing::kinematics::Angles;

/// One wingbeat cycle, top of the wrist path to the next top. Frames are indices from 0.
#[derive(Debug, Clone, Serialize)]
pub struct Wingbeat {
    /// 1 for the first complete cycle of the take.
    pub cycle: usize,
    /// Top of the wrist path: the downstroke starts.
    pub start_frame: usize,
    /// Bottom: the upstroke starts.
    pub bottom_frame: usize,
    /// The next top.
    pub end_frame: usize,
    /// Start to end, seconds.
    pub period_s: f64,
    /// Start to bottom, seconds.
    pub downstroke_s: f64,
    /// `downstroke_s / period_s`.
    pub downstroke_fraction: f64,
    /// `1 / period_s`, Hz.
    pub frequency_hz: f64,
}

/// The take's wingbeats: the complete cycles and their averages.
#[derive(Debug, Clone, Serialize)]
pub struct WingbeatSummary {
    /// Complete cycles in time order; empty when the take holds less than one.
    pub cycles: Vec<Wingbeat>,
    /// Cycles over their total duration, Hz; without a complete cycle, from the half beats
    /// between a top and a bottom; None when there is not even one of those.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frequency_hz: Option<f64>,
    /// The cycles' mean downstroke fraction; None without a complete cycle.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub downstroke_fraction: Option<f64>,
    /// The joint angles over the cycles (`wingbeat::cycle_statistics`); None until the fit has
    /// the angles, and when no cycle has them throughout.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angles: Option<CycleStatistics>,
}

/// Tops and bottoms of a height signal, each at least `threshold` from the last extreme of the
/// other kind: noise far below a wingbeat's amplitude cannot make a beat.
fn extremes(h: &[Option<f64>], threshold: f64) -> Vec<(usize, bool)> {
    let mut out: Vec<(usize, bool)> = Vec::new();
    let mut cand: Option<(usize, f64)> = None; // running extreme of the current direction
    let mut rising: Option<bool> = None;
    for (f, v) in h.iter().enumerate() {
        let Some(v) = *v else { continue };
        let Some((cf, cv)) = cand else {
            cand = Some((f, v));
            continue;
        };
        match rising {
            None => {
                if v - cv > threshold {
                    rising = Some(true);
                    cand = Some((f, v));
                } else if cv - v > threshold {
                    rising = Some(false);
                    cand = Some((f, v));
                }
            }
            Some(true) => {
                if v > cv {
                    cand = Some((f, v));
                } else if cv - v > threshold {
                    out.push((cf, true));
                    rising = Some(false);
                    cand = Some((f, v));
                }
            }
            Some(false) => {
                if v < cv {
                    cand = Some((f, v));
                } else if v - cv > threshold {
                    out.push((cf, false));
                    rising = Some(true);
                    cand = Some((f, v));
                }
            }
        }
    }
    out
}

/// Wingbeats from the wrist's height relative to the body reference (metres, per frame, None
/// where unseen) at `fps` frames per second. A top or bottom counts only when the height has
/// turned by a quarter of its whole range since the last extreme, so noise makes no beats.
pub fn wingbeats(wrist_height: &[Option<f64>], fps: f64) -> WingbeatSummary {
    let vals: Vec<f64> = wrist_height.iter().flatten().copied().collect();
    let range = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - vals.iter().cloned().fold(f64::INFINITY, f64::min);
    let ex = if range.is_finite() {
        extremes(wrist_height, 0.25 * range)
    } else {
        vec![]
    };
    let mut cycles = Vec::new();
    for w in ex.windows(3) {
        if let [(a, true), (b, false), (c, true)] = *w {
            let period = (c - a) as f64 / fps;
            let down = (b - a) as f64 / fps;
            cycles.push(Wingbeat {
                cycle: cycles.len() + 1,
                start_frame: a,
                bottom_frame: b,
                end_frame: c,
                period_s: period,
                downstroke_s: down,
                downstroke_fraction: down / period,
                frequency_hz: 1.0 / period,
            });
        }
    }
    let n = cycles.len() as f64;
    let (frequency_hz, downstroke_fraction) = if cycles.is_empty() {
        // Less than a full cycle: a half beat between a top and a bottom still gives a rate.
        let half = ex
            .windows(2)
            .map(|w| (w[1].0 - w[0].0) as f64 / fps)
            .collect::<Vec<_>>();
        let f =
            (!half.is_empty()).then(|| 1.0 / (2.0 * half.iter().sum::<f64>() / half.len() as f64));
        (f, None)
    } else {
        (
            Some(n / cycles.iter().map(|c| c.period_s).sum::<f64>()),
            Some(cycles.iter().map(|c| c.downstroke_fraction).sum::<f64>() / n),
        )
    };
    WingbeatSummary {
        cycles,
        frequency_hz,
        downstroke_fraction,
        angles: None,
    }
}

/// Steps in the phase grid the mean curves are given on, ends included.
pub const PHASE_STEPS: usize = 51;

/// Below this resultant length the cycles' extreme phases point every way at once: their
/// circular mean is not a timing, so none is given.
const MIN_RESULTANT: f64 = 1e-6;

/// One angle over the wingbeat cycles.
#[derive(Debug, Clone, Serialize)]
pub struct AngleCycle {
    /// How many cycles have the angle throughout (the ones the statistics are over).
    pub cycles_used: usize,
    /// Their `Wingbeat::cycle` numbers, in time order; the per-cycle values follow this order.
    pub cycles: Vec<usize>,
    /// Mean angle at each step of `CycleStatistics::phase`, degrees.
    pub mean_deg: Vec<f64>,
    /// Sample standard deviation over the cycles at each phase step, degrees; absent with a
    /// single cycle, where it is not defined.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sd_deg: Option<Vec<f64>>,
    /// Mean over cycles of the angle's largest minus its smallest value within the cycle,
    /// degrees.
    pub range_of_motion_deg: f64,
    /// Each cycle's range of motion, degrees.
    pub range_of_motion_per_cycle_deg: Vec<f64>,
    /// Mean over cycles of the largest |d angle / dt| within the cycle, degrees per millisecond.
    /// Central differences at the frames strictly inside the cycle, so a cycle's rate uses its
    /// own frames only (its two ends are the same phase, the wrist's top).
    pub peak_rate_deg_per_ms: f64,
    /// Each cycle's peak rate, degrees per millisecond.
    pub peak_rate_per_cycle_deg_per_ms: Vec<f64>,
    /// Circular mean phase (0..1 from the wrist's top) of the angle's maximum within a cycle;
    /// absent when the cycles' maxima are spread evenly around the cycle.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_phase: Option<f64>,
    /// As `max_phase`, for the minimum.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_phase: Option<f64>,
    /// `max_phase` times the mean period of the cycles used, milliseconds after the wrist's top.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_lag_ms: Option<f64>,
    /// `min_phase` times the mean period of the cycles used, milliseconds after the wrist's top.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_lag_ms: Option<f64>,
}

/// The joint angles over the take's wingbeat cycles. An angle no cycle has throughout is absent.
#[derive(Debug, Clone, Serialize)]
pub struct CycleStatistics {
    /// The phase grid of every `mean_deg` and `sd_deg`: 0 (wrist top) to 1 (next top) in
    /// `PHASE_STEPS` even steps.
    pub phase: Vec<f64>,
    /// Mean downstroke fraction of the cycles that contribute to at least one angle: the phase
    /// at which the upstroke starts, for shading a plot.
    pub downstroke_phase: f64,
    /// Humerus elevation (`Angles::elevation_deg`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub humerus_elevation_deg: Option<AngleCycle>,
    /// Humerus protraction (`Angles::protraction_deg`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub humerus_protraction_deg: Option<AngleCycle>,
    /// Elbow included angle (`Angles::elbow_deg`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub elbow_deg: Option<AngleCycle>,
    /// Wrist included angle (`Angles::wrist_deg`); absent when the hand is placed in no whole
    /// cycle.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wrist_deg: Option<AngleCycle>,
}

/// What one cycle gives for one angle.
struct OneCycle {
    cycle: usize,
    period_ms: f64,
    on_grid: Vec<f64>,
    range: f64,
    peak_rate: f64,
    max_phase: f64,
    min_phase: f64,
}

/// The statistics of the angles (`angles`, per frame, None where unfitted) over the wingbeat
/// `cycles` of a take at `fps` frames per second. None when no cycle lies within the angles with
/// at least one angle finite throughout, or when `fps` is not a positive number.
pub fn cycle_statistics(
    cycles: &[Wingbeat],
    angles: &[Option<Angles>],
    fps: f64,
) -> Option<CycleStatistics> {
    if !(fps.is_finite() && fps > 0.0) {
        return None;
    }
    // Frames that are not in the angles, or a cycle without a frame between its ends, give no
    // cycle: the cycles come from the wrist marker, the angles from the fit.
    let usable: Vec<&Wingbeat> = cycles
        .iter()
        .filter(|c| c.end_frame >= c.start_frame + 2 && c.end_frame < angles.len())
        .collect();
    let per_angle = |get: fn(&Angles) -> f64| -> Option<AngleCycle> {
        let one: Vec<OneCycle> = usable
            .iter()
            .filter_map(|c| one_cycle(c, angles, get, fps))
            .collect();
        summarise(&one)
    };
    let humerus_elevation_deg = per_angle(|a| a.elevation_deg);
    let humerus_protraction_deg = per_angle(|a| a.protraction_deg);
    let elbow_deg = per_angle(|a| a.elbow_deg);
    let wrist_deg = per_angle(|a| a.wrist_deg);
    let all = [
        &humerus_elevation_deg,
        &humerus_protraction_deg,
        &elbow_deg,
        &wrist_deg,
    ];
    let contributing: Vec<&Wingbeat> = usable
        .iter()
        .copied()
        .filter(|c| {
            all.iter()
                .flat_map(|a| a.iter())
                .any(|a| a.cycles.contains(&c.cycle))
        })
        .collect();
    if contributing.is_empty() {
        return None;
    }
    let downstroke_phase = contributing
        .iter()
        .map(|c| c.downstroke_fraction)
        .sum::<f64>()
        / contributing.len() as f64;
    Some(CycleStatistics {
        phase: phase_grid(),
        downstroke_phase,
        humerus_elevation_deg,
        humerus_protraction_deg,
        elbow_deg,
        wrist_deg,
    })
}

fn phase_grid() -> Vec<f64> {
    (0..PHASE_STEPS)
        .map(|i| i as f64 / (PHASE_STEPS - 1) as f64)
        .collect()
}

/// One angle over one cycle; None when a frame from its start to its end lacks the angle.
fn one_cycle(
    c: &Wingbeat,
    angles: &[Option<Angles>],
    get: fn(&Angles) -> f64,
    fps: f64,
) -> Option<OneCycle> {
    let v: Vec<f64> = angles
        .get(c.start_frame..=c.end_frame)?
        .iter()
        .map(|a| a.as_ref().map(get).filter(|x| x.is_finite()))
        .collect::<Option<_>>()?;
    let span = (v.len() - 1) as f64; // frames from top to top
    let on_grid = phase_grid()
        .iter()
        .map(|p| {
            let x = p * span;
            let i = (x.floor() as usize).min(v.len() - 2);
            let t = x - i as f64;
            v[i] + t * (v[i + 1] - v[i])
        })
        .collect();
    let (imax, vmax) = extreme(&v, |a, b| a > b);
    let (imin, vmin) = extreme(&v, |a, b| a < b);
    let peak_rate = v
        .windows(3)
        .map(|w| ((w[2] - w[0]) * fps / 2.0).abs())
        .fold(0.0, f64::max)
        / 1000.0;
    Some(OneCycle {
        cycle: c.cycle,
        period_ms: span / fps * 1000.0,
        on_grid,
        range: vmax - vmin,
        peak_rate,
        max_phase: refined(&v, imax) / span,
        min_phase: refined(&v, imin) / span,
    })
}

/// Index and value of the sample that beats every other by `better`; the first on a tie.
fn extreme(v: &[f64], better: impl Fn(f64, f64) -> bool) -> (usize, f64) {
    v.iter().enumerate().fold(
        (0, v[0]),
        |(bi, bv), (i, &x)| {
            if better(x, bv) { (i, x) } else { (bi, bv) }
        },
    )
}

/// The extreme at sample `i`, moved to the vertex of the parabola through it and its neighbours:
/// an 18 Hz beat at 250 fps has 14 frames, so a whole frame is 7 % of the cycle, too coarse for
/// a lag. Left at the sample at the cycle's ends, whose outer neighbour is another cycle's.
fn refined(v: &[f64], i: usize) -> f64 {
    if i == 0 || i + 1 >= v.len() {
        return i as f64;
    }
    let (a, b, c) = (v[i - 1], v[i], v[i + 1]);
    let denom = a - 2.0 * b + c;
    if denom == 0.0 {
        return i as f64;
    }
    // Within half a frame by construction (b is the sampled extreme); the clamp guards rounding.
    i as f64 + (0.5 * (a - c) / denom).clamp(-0.5, 0.5)
}

/// Circular mean of phases in 0..1, in 0..1; None when they cancel out.
fn circular_mean(phases: impl Iterator<Item = f64>) -> Option<f64> {
    let (mut s, mut c, mut n) = (0.0, 0.0, 0usize);
    for p in phases {
        let th = std::f64::consts::TAU * p;
        s += th.sin();
        c += th.cos();
        n += 1;
    }
    if n == 0 || (s * s + c * c).sqrt() / (n as f64) < MIN_RESULTANT {
        return None;
    }
    let p = (s.atan2(c) / std::f64::consts::TAU).rem_euclid(1.0);
    // rem_euclid of a tiny negative rounds to 1.0: that is the top, phase 0.
    Some(if p >= 1.0 { 0.0 } else { p })
}

fn summarise(one: &[OneCycle]) -> Option<AngleCycle> {
    if one.is_empty() {
        return None;
    }
    let n = one.len() as f64;
    let mean = |f: &dyn Fn(&OneCycle) -> f64| one.iter().map(f).sum::<f64>() / n;
    let mean_deg: Vec<f64> = (0..PHASE_STEPS)
        .map(|k| mean(&|o: &OneCycle| o.on_grid[k]))
        .collect();
    let sd_deg = (one.len() > 1).then(|| {
        mean_deg
            .iter()
            .enumerate()
            .map(|(k, m)| {
                let ss: f64 = one.iter().map(|o| (o.on_grid[k] - m).powi(2)).sum();
                (ss / (n - 1.0)).sqrt()
            })
            .collect()
    });
    let period_ms = mean(&|o: &OneCycle| o.period_ms);
    let max_phase = circular_mean(one.iter().map(|o| o.max_phase));
    let min_phase = circular_mean(one.iter().map(|o| o.min_phase));
    Some(AngleCycle {
        cycles_used: one.len(),
        cycles: one.iter().map(|o| o.cycle).collect(),
        mean_deg,
        sd_deg,
        range_of_motion_deg: mean(&|o: &OneCycle| o.range),
        range_of_motion_per_cycle_deg: one.iter().map(|o| o.range).collect(),
        peak_rate_deg_per_ms: mean(&|o: &OneCycle| o.peak_rate),
        peak_rate_per_cycle_deg_per_ms: one.iter().map(|o| o.peak_rate).collect(),
        max_phase,
        min_phase,
        max_lag_ms: max_phase.map(|p| p * period_ms),
        min_lag_ms: min_phase.map(|p| p * period_ms),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    const FPS: f64 = 1000.0;
    /// Frames per cycle: 16.7 Hz at `FPS`, a starling's beat.
    const T: usize = 60;
    const N_CYCLES: usize = 4;
    const FIRST: usize = 7;

    /// Cycles of `T` frames from frame `FIRST`, the downstroke 45 % of each.
    fn cycles(n: usize) -> Vec<Wingbeat> {
        (0..n)
            .map(|k| {
                let s = FIRST + k * T;
                let b = s + 27;
                Wingbeat {
                    cycle: k + 1,
                    start_frame: s,
                    bottom_frame: b,
                    end_frame: s + T,
                    period_s: T as f64 / FPS,
                    downstroke_s: (b - s) as f64 / FPS,
                    downstroke_fraction: (b - s) as f64 / T as f64,
                    frequency_hz: FPS / T as f64,
                }
            })
            .collect()
    }

    /// `mean + amp sin(2π (phase - lag))`, phase counted in cycles from frame `FIRST`.
    fn sine(f: usize, mean: f64, amp: f64, lag: f64) -> f64 {
        let phase = (f as f64 - FIRST as f64) / T as f64;
        mean + amp * (TAU * (phase - lag)).sin()
    }

    /// Elevation, protraction, elbow and wrist as sinusoids lagging the wrist's top by 0.1, 0.35,
    /// 0.2 and 0.6 of a cycle, over a few frames more than `N_CYCLES` cycles.
    fn series() -> Vec<Option<Angles>> {
        (0..FIRST + N_CYCLES * T + 5)
            .map(|f| {
                Some(Angles {
                    elevation_deg: sine(f, 10.0, 40.0, 0.1),
                    protraction_deg: sine(f, 5.0, 20.0, 0.35),
                    elbow_deg: sine(f, 120.0, 30.0, 0.2),
                    wrist_deg: sine(f, 150.0, 25.0, 0.6),
                })
            })
            .collect()
    }

    /// Distance between two phases around the cycle.
    fn phase_gap(a: f64, b: f64) -> f64 {
        let d = (a - b).rem_euclid(1.0);
        d.min(1.0 - d)
    }

    #[test]
    fn sinusoids_give_their_range_rate_and_extreme_phases() {
        let s = cycle_statistics(&cycles(N_CYCLES), &series(), FPS).expect("statistics");
        assert_eq!(s.phase.len(), PHASE_STEPS);
        assert_eq!((s.phase[0], s.phase[PHASE_STEPS - 1]), (0.0, 1.0));
        assert!((s.downstroke_phase - 0.45).abs() < 1e-12);
        let period_ms = T as f64 / FPS * 1000.0;
        let frame = 1.0 / T as f64;
        let expect = [
            (s.humerus_elevation_deg.as_ref(), 10.0, 40.0, 0.1),
            (s.humerus_protraction_deg.as_ref(), 5.0, 20.0, 0.35),
            (s.elbow_deg.as_ref(), 120.0, 30.0, 0.2),
            (s.wrist_deg.as_ref(), 150.0, 25.0, 0.6),
        ];
        for (a, mean, amp, lag) in expect {
            let a = a.expect("every angle is finite throughout");
            assert_eq!(a.cycles_used, N_CYCLES);
            assert_eq!(a.cycles, vec![1, 2, 3, 4]);
            // Sampling misses the true extremes by at most half a frame: 1 - cos(π/T).
            let rom = 2.0 * amp;
            assert!(
                (a.range_of_motion_deg - rom).abs() < rom * 0.002,
                "ROM {} for {rom}",
                a.range_of_motion_deg
            );
            // Central differences read sin(ωΔt)/(ωΔt) of the rate, 0.9982 at T = 60.
            let rate = amp * TAU / (T as f64 / FPS) / 1000.0;
            assert!(
                (a.peak_rate_deg_per_ms - rate).abs() < rate * 0.005,
                "peak rate {} for {rate}",
                a.peak_rate_deg_per_ms
            );
            let max_phase = a.max_phase.expect("max phase");
            let min_phase = a.min_phase.expect("min phase");
            assert!(
                phase_gap(max_phase, lag + 0.25) < frame,
                "max at {max_phase}"
            );
            assert!(
                phase_gap(min_phase, lag + 0.75) < frame,
                "min at {min_phase}"
            );
            let lag_ms = a.max_lag_ms.expect("max lag");
            assert!((lag_ms - max_phase * period_ms).abs() < 1e-9);
            // Identical cycles: no spread; the mean is the sinusoid, to interpolation error.
            let sd = a.sd_deg.as_ref().expect("sd over four cycles");
            assert!(sd.iter().all(|x| *x < 1e-9), "sd {sd:?}");
            for (p, m) in s.phase.iter().zip(&a.mean_deg) {
                let truth = mean + amp * (TAU * (p - lag)).sin();
                assert!(
                    (m - truth).abs() < amp * 0.002,
                    "{m} vs {truth} at phase {p}"
                );
            }
        }
    }

    #[test]
    fn cycles_that_differ_have_a_spread() {
        // The elbow's amplitude grows by 5 degrees a cycle; zero at the tops so the series stays
        // continuous where one cycle ends and the next starts.
        let amps = [20.0, 25.0, 30.0, 35.0];
        let mut a = series();
        for (f, x) in a.iter_mut().enumerate() {
            let k = (f.saturating_sub(FIRST) / T).min(N_CYCLES - 1);
            x.as_mut().unwrap().elbow_deg = sine(f, 120.0, amps[k], 0.0);
        }
        let s = cycle_statistics(&cycles(N_CYCLES), &a, FPS).expect("statistics");
        let e = s.elbow_deg.expect("elbow");
        for (rom, amp) in e.range_of_motion_per_cycle_deg.iter().zip(amps) {
            assert!((rom - 2.0 * amp).abs() < 1e-9, "ROM {rom} for {amp}");
        }
        let rates: Vec<f64> = amps
            .iter()
            .map(|a| a * TAU / (T as f64 / FPS) / 1000.0)
            .collect();
        for (r, want) in e.peak_rate_per_cycle_deg_per_ms.iter().zip(&rates) {
            assert!((r - want).abs() < want * 0.005, "rate {r} for {want}");
        }
        let sd = e.sd_deg.expect("sd");
        // Near the peak (phase 0.24) the spread is the amplitudes' own, sd of 20..35 by 5.
        let at = |q: f64| s.phase.iter().position(|p| (p - q).abs() < 1e-9).unwrap();
        let amp_sd = (125.0f64 / 3.0).sqrt();
        let want = amp_sd * (TAU * 0.24).sin();
        assert!(
            (sd[at(0.24)] - want).abs() < 0.02,
            "sd {} for {want}",
            sd[at(0.24)]
        );
        // And none where every cycle crosses the mean.
        assert!(sd[at(0.0)] < 1e-9 && sd[at(0.5)] < 1e-9, "sd {sd:?}");
        // The other angles' cycles are still identical.
        let el = s.humerus_elevation_deg.expect("elevation");
        assert!(el.sd_deg.unwrap().iter().all(|x| *x < 1e-9));
    }

    #[test]
    fn a_cycle_with_a_missing_frame_is_left_out_for_that_angle() {
        let mut a = series();
        // The hand unplaced in one frame of cycle 2: only the wrist loses it.
        a[FIRST + T + 30].as_mut().unwrap().wrist_deg = f64::NAN;
        // Cycle 3 has an unfitted frame: every angle loses it.
        a[FIRST + 2 * T + 10] = None;
        let s = cycle_statistics(&cycles(N_CYCLES), &a, FPS).expect("statistics");
        let w = s.wrist_deg.expect("wrist");
        assert_eq!((w.cycles_used, w.cycles.clone()), (2, vec![1, 4]));
        assert_eq!(w.range_of_motion_per_cycle_deg.len(), 2);
        let e = s.elbow_deg.expect("elbow");
        assert_eq!((e.cycles_used, e.cycles), (3, vec![1, 2, 4]));
        // A NaN at a cycle's end is inside it too (cycle 4 ends on frame FIRST + 4T).
        a[FIRST + 4 * T].as_mut().unwrap().elbow_deg = f64::NAN;
        let s = cycle_statistics(&cycles(N_CYCLES), &a, FPS).expect("statistics");
        assert_eq!(s.elbow_deg.expect("elbow").cycles, vec![1, 2]);
    }

    #[test]
    fn an_extreme_at_the_cycle_boundary_averages_near_the_top_not_half_way() {
        // Elevation peaks a frame after the top in odd cycles and a frame before the next top in
        // even ones: phases 1/60 and 59/60, whose plain mean is 0.5.
        let mut a = series();
        for (f, x) in a.iter_mut().enumerate() {
            let k = f.saturating_sub(FIRST) / T;
            let lag = if k.is_multiple_of(2) { 1.0 } else { -1.0 } / T as f64;
            x.as_mut().unwrap().elevation_deg = sine(f, 10.0, 40.0, lag - 0.25);
        }
        let s = cycle_statistics(&cycles(N_CYCLES), &a, FPS).expect("statistics");
        let el = s.humerus_elevation_deg.expect("elevation");
        let p = el.max_phase.expect("max phase");
        assert!(phase_gap(p, 0.0) < 1.0 / T as f64, "max phase {p}");
        assert!((0.0..1.0).contains(&p));
        let lag = el.max_lag_ms.expect("lag");
        assert!(!(1.0..=59.0).contains(&lag), "lag {lag} ms");
    }

    #[test]
    fn maxima_spread_evenly_give_no_phase_and_no_nan() {
        // Peaks at phases 0.25 and 0.75 in alternate cycles cancel: no mean timing.
        let mut a = series();
        for (f, x) in a.iter_mut().enumerate() {
            let k = f.saturating_sub(FIRST) / T;
            let lag = if k.is_multiple_of(2) { 0.0 } else { 0.5 };
            x.as_mut().unwrap().elbow_deg = sine(f, 120.0, 30.0, lag);
        }
        let s = cycle_statistics(&cycles(2), &a, FPS).expect("statistics");
        let e = s.elbow_deg.as_ref().expect("elbow");
        assert!(e.max_phase.is_none() && e.max_lag_ms.is_none(), "{e:?}");
        let json = serde_json::to_string(&s).unwrap();
        assert!(!json.contains("null") && !json.contains("NaN"), "{json}");
    }

    #[test]
    fn an_angle_no_cycle_has_is_absent() {
        let mut a = series();
        for x in a.iter_mut() {
            x.as_mut().unwrap().wrist_deg = f64::NAN;
        }
        let s = cycle_statistics(&cycles(N_CYCLES), &a, FPS).expect("statistics");
        assert!(s.wrist_deg.is_none() && s.elbow_deg.is_some());
        let json = serde_json::to_value(&s).unwrap();
        assert!(json.get("wrist_deg").is_none());
        assert!(json.get("elbow_deg").is_some());
        // One cycle: statistics but no spread.
        let s = cycle_statistics(&cycles(1), &a, FPS).expect("one cycle");
        let e = s.elbow_deg.expect("elbow");
        assert_eq!(e.cycles_used, 1);
        assert!(e.sd_deg.is_none());
        assert!(!serde_json::to_string(&e).unwrap().contains("null"));
    }

    #[test]
    fn without_a_complete_cycle_there_are_none() {
        let a = series();
        assert!(cycle_statistics(&[], &a, FPS).is_none());
        // Cycles past the end of the angles.
        assert!(cycle_statistics(&cycles(N_CYCLES + 1)[N_CYCLES..], &a, FPS).is_none());
        // No frame fitted.
        let unfitted = vec![None; a.len()];
        assert!(cycle_statistics(&cycles(N_CYCLES), &unfitted, FPS).is_none());
        assert!(cycle_statistics(&cycles(N_CYCLES), &a, 0.0).is_none());
        assert!(cycle_statistics(&cycles(N_CYCLES), &a, f64::NAN).is_none());
    }
}
