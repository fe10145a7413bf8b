//! Reading the sample files: what each one must give, and how the damaged ones are refused.

use super::common;
use wingfit_core::formats::c3d::{C3dError, Processor, read};

fn assert_same_points(
    a: &wingfit_core::formats::c3d::C3d,
    b: &wingfit_core::formats::c3d::C3d,
    what: &str,
    masks: bool,
) {
    assert_eq!(a.labels, b.labels, "{what}: labels");
    assert_eq!(a.frames.len(), b.frames.len(), "{what}: frames");
    for (f, (fa, fb)) in a.frames.iter().zip(&b.frames).enumerate() {
        for (p, (sa, sb)) in fa.iter().zip(fb).enumerate() {
            match (sa, sb) {
                (None, None) => {}
                (Some(sa), Some(sb)) => {
                    for k in 0..3 {
                        let tol = 1e-4 * sa.xyz[k].abs().max(1.0);
                        assert!(
                            (sa.xyz[k] - sb.xyz[k]).abs() <= tol,
                            "{what}: frame {f} point {p}"
                        );
                    }
                    assert!(
                        (sa.residual - sb.residual).abs() < 1e-5,
                        "{what}: residual at frame {f} point {p}"
                    );
                    if masks {
                        assert_eq!(
                            sa.camera_mask, sb.camera_mask,
                            "{what}: camera mask at frame {f} point {p}"
                        );
                    }
                }
                _ => panic!("{what}: missing differs at frame {f} point {p}"),
            }
        }
    }
}

#[test]
fn sample01_reads_the_same_on_every_processor_and_data_type() {
    let Some(data) = common::Data::find() else {
        return;
    };
    let pi = data.read("Eb015pi.c3d");
    assert_eq!(
        (
            pi.labels.len(),
            pi.frames.len(),
            pi.rate_hz,
            pi.units.as_str()
        ),
        (26, 450, 50.0, "mm")
    );
    assert_eq!((pi.processor, pi.float_data), (Processor::Intel, false));
    assert_eq!(&pi.labels[..3], ["RFT1", "RFT2", "RFT3"]);
    // Checked against ezc3d and the `c3d` package (check.py): frame 1, point 1.
    let s = pi.frames[0][0].unwrap();
    assert_eq!(s.camera_mask, 0x3e);
    assert!((s.residual - 16.0 * 0.083333336).abs() < 1e-6);
    assert!(pi.frames[0][3].is_none(), "point 4 of frame 1 is missing");
    for (name, processor, float) in [
        ("Eb015pr.c3d", Processor::Intel, true),
        ("Eb015vr.c3d", Processor::Dec, true),
        ("Eb015si.c3d", Processor::Mips, false),
    ] {
        let other = data.read(name);
        assert_eq!(
            (other.processor, other.float_data),
            (processor, float),
            "{name}"
        );
        assert_same_points(&pi, &other, name, true);
        assert_eq!(other.events, pi.events, "{name}: header events");
    }
    assert_eq!(pi.events.len(), 3);
    assert_eq!(pi.events[0].label, "RIC");
    assert!((pi.events[0].time_s - 2.72).abs() < 1e-6);
}

#[test]
fn sample02_dec_integers_match_intel_floats() {
    let Some(data) = common::Data::find() else {
        return;
    };
    let real = data.read("pc_real.c3d");
    let dec = data.read("DEC_INT.C3D");
    assert_eq!(
        (real.labels.len(), real.frames.len(), real.rate_hz),
        (36, 89, 50.0)
    );
    assert_eq!((dec.processor, dec.float_data), (Processor::Dec, false));
    // The two files disagree on 96 camera masks (ezc3d and `c3d` read them as we do).
    assert_same_points(&real, &dec, "DEC_INT.C3D", false);
}

#[test]
fn dance_takes_the_frame_count_its_data_holds() {
    let Some(data) = common::Data::find() else {
        return;
    };
    // Header: frames 1..499; POINT:FRAMES: 500; the data section holds 499 (and ANALOG:OFFSET
    // is float, which c3dio refuses). POINT:DATA_START is 0, the header's 8 is right.
    let dance = data.read("Dance.c3d");
    assert_eq!((dance.labels.len(), dance.frames.len()), (40, 499));
    assert!((dance.rate_hz - 65.0533).abs() < 1e-3, "{}", dance.rate_hz);
    assert!(dance.float_data);
    assert_eq!(dance.frames[0][0].unwrap().residual, 1.0);
    // With room for one more frame (40 points and 8 analog floats), the larger count wins.
    let mut longer = data.bytes("Dance.c3d");
    longer.resize(longer.len() + (40 * 4 + 8) * 4, 0);
    assert_eq!(read(&longer).unwrap().frames.len(), 500);
}

#[test]
fn other_samples() {
    let Some(data) = common::Data::find() else {
        return;
    };
    let bkin = data.read("BKINtechnologies.c3d");
    assert_eq!(
        (
            bkin.labels.len(),
            bkin.frames.len(),
            bkin.rate_hz,
            bkin.units.as_str()
        ),
        (2, 5065, 1000.0, "m")
    );
    assert_eq!(bkin.labels, ["Right_Hand", "Left_Hand"]);
    // 20 analog channels sit between the frames; skipping them keeps the hand path smooth.
    let x: Vec<f64> = bkin.frames.iter().map(|f| f[0].unwrap().xyz[0]).collect();
    assert!(x.windows(2).all(|w| (w[0] - w[1]).abs() < 0.01));

    let cube = data.read("MyCube.c3d");
    assert_eq!(
        (cube.labels.len(), cube.frames.len(), cube.first_frame),
        (14, 1, 1)
    );
    assert!(cube.frames[0].iter().all(|s| s.unwrap().residual == 0.0));

    let shd = data.read("shd01.c3d");
    assert_eq!(
        (
            shd.first_frame,
            shd.rate_hz,
            shd.labels.len(),
            shd.frames.len()
        ),
        (91, 250.0, 27, 237)
    );
    assert!(
        shd.labels.iter().all(|l| l.contains(':')),
        "subject prefixes are kept: {:?}",
        shd.labels
    );
}

#[test]
fn damaged_files_are_refused_with_a_reason() {
    let Some(data) = common::Data::find() else {
        return;
    };
    assert_eq!(read(&data.bytes("Empty.c3d")), Err(C3dError::Empty));
    assert_eq!(read(&[]).unwrap_err().to_string(), "the file is empty");
    let bad = read(&data.bytes("bad_parameter_section.c3d")).unwrap_err();
    assert!(matches!(bad, C3dError::CorruptParameters(_)), "{bad}");
    assert!(
        bad.to_string().starts_with(
            "the parameter section is corrupt: parameter LABELS of group EVENT runs past"
        ),
        "{bad}"
    );

    let mut file = data.bytes("Eb015pi.c3d");
    file[512 + 3] = 91;
    assert_eq!(
        read(&file).unwrap_err().to_string(),
        "unknown processor type 91"
    );

    // Cut inside frame 38: 37 frames are whole.
    let file = data.bytes("Eb015pi.c3d");
    let frame = (26 * 4 + 16 * 4) * 2; // 26 points and 16 x 4 analog samples of int16
    let cut = &file[..10 * 512 + 37 * frame + 5];
    assert_eq!(
        read(cut).unwrap_err().to_string(),
        "the data section ends at frame 37 of 450"
    );
    assert_eq!(read(&file[..300]), Err(C3dError::TooShort(300)));
}
