//! Writing, then reading back with our reader (check.py also reads the files with ezc3d and `c3d`).

use super::common;
use wingfit_core::formats::c3d::{C3d, Event, PROVENANCE, Processor, Sample, read, write};

fn trial(n_points: usize, n_frames: usize) -> C3d {
    let residuals = [0.0, 0.2, 1.4, 2.6, 300.0, f64::NAN];
    let frames = (0..n_frames)
        .map(|f| {
            (0..n_points)
                .map(|p| match (f + p) % 7 {
                    0 => None,
                    k => Some(Sample {
                        xyz: [p as f64 * 1.5, f as f64 * -0.25, 1000.0 + f as f64 / 3.0],
                        residual: residuals[k - 1],
                        camera_mask: (p % 256) as u8,
                    }),
                })
                .collect()
        })
        .collect();
    C3d {
        labels: (0..n_points).map(|i| format!("wing{i}")).collect(),
        descriptions: (0..n_points).map(|i| format!("marker {i}")).collect(),
        rate_hz: 500.0,
        first_frame: 91,
        units: "mm".into(),
        frames,
        events: vec![
            Event {
                label: "Downstroke".into(),
                context: "Right".into(),
                time_s: 0.012,
            },
            Event {
                label: "Upstroke".into(),
                context: "Left".into(),
                time_s: 75.5,
            },
        ],
        processor: Processor::Intel,
        float_data: true,
    }
}

#[test]
fn round_trip_keeps_points_events_and_residual_meaning() {
    let original = trial(300, 20); // 300 points: LABELS2 and DESCRIPTIONS2
    let bytes = write(&original);
    assert_eq!(bytes.len() % 512, 0);
    let back = read(&bytes).unwrap();
    assert_eq!(back.labels, original.labels);
    assert_eq!(back.descriptions, original.descriptions);
    assert_eq!(
        (back.rate_hz, back.first_frame, back.units.as_str()),
        (500.0, 91, "mm")
    );
    assert_eq!((back.processor, back.float_data), (Processor::Intel, true));
    assert_eq!(back.events.len(), 2);
    for (a, b) in back.events.iter().zip(&original.events) {
        assert_eq!((&a.label, &a.context), (&b.label, &b.context));
        assert!((a.time_s - b.time_s).abs() < 1e-5);
    }
    for (f, (fa, fb)) in back.frames.iter().zip(&original.frames).enumerate() {
        for (p, (a, b)) in fa.iter().zip(fb).enumerate() {
            let Some(b) = b else {
                assert!(a.is_none(), "frame {f} point {p} should be missing");
                continue;
            };
            let a = a.expect("present");
            assert_eq!(a.xyz, b.xyz.map(|v| f64::from(v as f32)));
            assert_eq!(a.camera_mask, b.camera_mask & 0x7f);
            // Scale -1: whole units; filled stays 0, measured is never 0.
            let expected = match b.residual {
                0.0 => 0.0,
                r if r.is_nan() => 1.0,
                r => r.round().clamp(1.0, 255.0),
            };
            assert_eq!(a.residual, expected, "frame {f} point {p}");
        }
    }
    let text = String::from_utf8_lossy(&bytes);
    assert!(text.contains("WINGFIT") && text.contains(PROVENANCE));
}

#[test]
fn negative_residuals_and_bad_coordinates_are_written_missing() {
    let mut c3d = trial(3, 1);
    c3d.frames[0] = vec![
        Some(Sample {
            xyz: [1.0, 2.0, 3.0],
            residual: -1.0,
            camera_mask: 0,
        }),
        Some(Sample {
            xyz: [f64::NAN, 2.0, 3.0],
            residual: 1.0,
            camera_mask: 0,
        }),
        Some(Sample {
            xyz: [1.0, 2.0, 3.0],
            residual: 1e-9,
            camera_mask: 0,
        }),
    ];
    let back = read(&write(&c3d)).unwrap();
    assert_eq!(back.frames[0][0], None);
    assert_eq!(back.frames[0][1], None);
    assert_eq!(
        back.frames[0][2].unwrap().residual,
        1.0,
        "a tiny measured residual stays measured"
    );
}

#[test]
fn an_empty_trial_round_trips() {
    let empty = C3d {
        labels: vec![],
        descriptions: vec![],
        frames: vec![],
        events: vec![],
        ..trial(0, 0)
    };
    let back = read(&write(&empty)).unwrap();
    assert!(back.labels.is_empty() && back.frames.is_empty() && back.events.is_empty());
}

#[test]
fn sample_files_round_trip() {
    let Some(data) = common::Data::find() else {
        return;
    };
    for name in [
        "Eb015vr.c3d",
        "Dance.c3d",
        "shd01.c3d",
        "BKINtechnologies.c3d",
    ] {
        let original = data.read(name);
        let back = read(&write(&original)).unwrap();
        assert_eq!(
            (back.labels, back.frames.len()),
            (original.labels, original.frames.len()),
            "{name}"
        );
        assert_eq!(
            (back.first_frame, back.units),
            (original.first_frame, original.units),
            "{name}"
        );
        assert_eq!(back.events.len(), original.events.len(), "{name}");
    }
}
