//! Rig and session files, and the landmark rules they share.

use std::collections::BTreeMap;
use std::path::Path;

use wingfit_core::capture::{Provenance, Sample3, Tracks3d};
use wingfit_core::wing::Markers;
use wingfit_core::wing::Rig;

fn rigs() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../rigs")
}

#[test]
fn the_shipped_rigs_load() {
    let b = Rig::load(&rigs().join("red_winged_blackbird.toml")).unwrap();
    assert_eq!(b.feathers.len(), 18);
    assert_eq!(
        b.feathers
            .iter()
            .filter(|f| f.name.starts_with('p'))
            .count(),
        9
    );
    assert!((b.bones.humerus.length - 0.02567).abs() < 1e-9);
    let p = Rig::load(&rigs().join("pigeon.toml")).unwrap();
    assert_eq!(p.feathers.len(), 19);
    assert!((p.bones.manus.length - 0.0625).abs() < 1e-9);
}

#[test]
fn rig_errors_name_the_line_or_field() {
    let text = std::fs::read_to_string(rigs().join("red_winged_blackbird.toml")).unwrap();
    let dir = tempfile_dir();
    let bad = text.replacen("estimate = true", "estimate = true\ncolour = \"red\"", 1);
    let p = dir.join("bad_rig.toml");
    std::fs::write(&p, &bad).unwrap();
    let e = Rig::load(&p).unwrap_err().to_string();
    let line = bad.lines().position(|l| l.starts_with("colour")).unwrap() + 1;
    assert!(
        e.contains("bad_rig.toml") && e.contains(&format!("line {line}")) && e.contains("colour"),
        "{e}"
    );
    // A name of the rig's own on a bone needs its place along the bone; a name must be one.
    let bad = text.replacen("landmark = \"elbow\"", "landmark = \"knee\"", 1);
    std::fs::write(&p, &bad).unwrap();
    let e = Rig::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("`knee` on the humerus has no default place") && e.contains("markers["),
        "{e}"
    );
    let bad = text.replacen("landmark = \"elbow\"", "landmark = \"Elbow 2\"", 1);
    std::fs::write(&p, &bad).unwrap();
    let e = Rig::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("`Elbow 2` is not a landmark's name") && e.contains("markers["),
        "{e}"
    );
    // A tail is a plausible length, its root a place near the shoulders; a body mesh stays in
    // the rig's folder.
    for (from, to, want) in [
        ("length = 0.085", "length = 0.0", "tail.length"),
        (
            "root = [-0.0728, 0.0, -0.0025]",
            "root = [-7.0, 0.0, 0.0]",
            "tail.root",
        ),
        (
            "meshes/red_winged_blackbird_body.obj",
            "../body.obj",
            "inside the rig's folder",
        ),
    ] {
        assert!(text.contains(from), "{from}");
        std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
        let e = Rig::load(&p).unwrap_err().to_string();
        assert!(e.contains(want) && e.contains("bad_rig.toml"), "{e}");
    }
    // The curve's control points are landmarks the rig knows.
    let bad = text.replacen("\"p4_tip\"", "\"p7_tip\"", 1);
    std::fs::write(&p, &bad).unwrap();
    let e = Rig::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("unknown landmark `p7_tip`") && e.contains("curve.control"),
        "{e}"
    );
    let good = bad + "\n[[markers]]\nlandmark = \"p7_tip\"\non = \"feather:p7\"\n";
    std::fs::write(&p, &good).unwrap();
    let rig = Rig::load(&p).unwrap();
    assert!(rig.knows("p7_tip") && rig.knows("hip") && !rig.knows("p6_tip"));
    std::fs::remove_dir_all(dir).ok();
}

fn tempfile_dir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("wingfit-rig-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_dorsal_duplicate_merges_with_its_ventral_twin() {
    let mut t = Tracks3d::new(vec!["pt1".into(), "pt2".into()], 3);
    let s = |x: f64, p: Provenance| Sample3 {
        xyz: [x, 0.0, 0.0],
        provenance: p,
        cameras: 0,
        residual: f64::NAN,
    };
    t.set(0, 0, s(1.0, Provenance::Measured));
    t.set(1, 0, s(3.0, Provenance::Filled));
    t.set(0, 1, s(5.0, Provenance::Measured));
    t.set(1, 2, s(7.0, Provenance::Measured));
    let map: BTreeMap<String, String> = [("pt1", "wrist"), ("pt2", "wrist_dorsal")]
        .map(|(a, b)| (a.to_owned(), b.to_owned()))
        .into();
    let m = Markers::from_tracks(&t, &map).unwrap();
    assert_eq!(m.landmarks().collect::<Vec<_>>(), ["wrist"]);
    assert_eq!(m.get("wrist", 0).unwrap().x, 2.0);
    assert_eq!(m.provenance("wrist", 0), Provenance::Filled);
    assert_eq!(m.get("wrist", 1).unwrap().x, 5.0);
    assert_eq!(m.get("wrist", 2).unwrap().x, 7.0);
}

#[test]
fn an_error_in_the_second_camera_points_at_the_second_camera() {
    let dir = tempfile_dir();
    let p = dir.join("two_cameras.toml");
    std::fs::write(
        &p,
        "fps = 500\nunits = \"m\"\nup = \"+z\"\n[capture]\ndlt = \"c.csv\"\nxypts = \"x.csv\"\n[markers]\nwrist = \"wrist\"\n\
         [[camera]]\nname = \"side\"\nimage_size = [1280, 1024]\npixel_center = 0\n\
         [[camera]]\nname = \"rear\"\nimage_size = [1280, 1024]\npixel_center = 2\n",
    )
    .unwrap();
    let e = wingfit_core::session::Session::load(&p)
        .unwrap_err()
        .to_string();
    // Line 16 is the second camera's pixel_center; the first camera's is line 12.
    assert!(
        e.contains("line 16") && e.contains("camera[1].pixel_center"),
        "{e}"
    );
}

/// `[wings]`: each wing's markers with the shared `[markers]`, the rig's side first, and the
/// mistakes refused with the line and key.
#[test]
fn wings_split_a_two_wing_session_and_refuse_what_is_ambiguous() {
    use wingfit_core::session::Session;
    use wingfit_core::wing::Side;
    let dir = tempfile_dir();
    let head =
        "fps = 500\nunits = \"m\"\nup = \"+z\"\n[capture]\ndlt = \"c.csv\"\nxypts = \"x.csv\"\n";
    let load = |name: &str, body: &str| {
        let p = dir.join(name);
        std::fs::write(&p, format!("{head}{body}")).unwrap();
        Session::load(&p)
    };
    let s = load(
        "wings.toml",
        "[markers]\nhip = \"hip\"\n[wings.left]\nLw = \"wrist\"\nLe = \"elbow\"\n[wings.right]\nRw = \"wrist\"\n",
    )
    .unwrap();
    assert_eq!(s.fitted_wings(Side::Right), [Side::Right, Side::Left]);
    assert_eq!(s.fitted_wings(Side::Left), [Side::Left, Side::Right]);
    let left = s.for_wing(Side::Left, Side::Right);
    assert!(left.mirror && left.wings.is_empty());
    assert_eq!(
        left.markers
            .iter()
            .map(|(p, l)| format!("{p}={l}"))
            .collect::<Vec<_>>(),
        ["Le=elbow", "Lw=wrist", "hip=hip"]
    );
    let right = s.for_wing(Side::Right, Side::Right);
    assert!(!right.mirror && right.markers.len() == 2);
    // A wing's landmark the rig does not know is named by its own table's key and line.
    let rig = Rig::load(&rigs().join("red_winged_blackbird.toml")).unwrap();
    let bad = load(
        "bad_name.toml",
        "[markers]\nhip = \"hip\"\n[wings.left]\nLw = \"wristt\"\n",
    )
    .unwrap();
    let e = bad
        .check_marker_names(&rig, std::path::Path::new("rig.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("wings.left.Lw") && e.contains("line 10"), "{e}");
    // One wing named: that one is fitted, whichever side the rig describes.
    let one = load(
        "one.toml",
        "[markers]\nhip = \"hip\"\n[wings.left]\nLw = \"wrist\"\n",
    )
    .unwrap();
    assert_eq!(one.fitted_wings(Side::Right), [Side::Left]);
    for (name, body, want) in [
        (
            "mirror.toml",
            "mirror = true\n[markers]\nhip = \"hip\"\n[wings.left]\nLw = \"wrist\"\n",
            "line 1, field `mirror`",
        ),
        (
            "bad_name_in_wing.toml",
            "[markers]\nhip = \"hip\"\n[wings.left]\nLw = \"Wrist 2\"\n",
            "wings.left.Lw",
        ),
        (
            "shared.toml",
            "[markers]\nwrist = \"wrist\"\n[wings.left]\nLw = \"wrist\"\n",
            "wings.left.Lw",
        ),
        (
            "twice.toml",
            "[markers]\nhip = \"hip\"\n[wings.left]\nw = \"wrist\"\n[wings.right]\nw = \"wrist\"\n",
            "already mapped",
        ),
        (
            "empty.toml",
            "[markers]\nhip = \"hip\"\n[wings.left]\n",
            "maps no capture point",
        ),
        (
            "front.toml",
            "[markers]\nhip = \"hip\"\n[wings.front]\nw = \"wrist\"\n",
            "front",
        ),
    ] {
        // `mirror` sits before [capture] in a session; the file is rebuilt with it there.
        let e = match body.strip_prefix("mirror = true\n") {
            Some(rest) => {
                let p = dir.join(name);
                std::fs::write(&p, format!("mirror = true\n{head}{rest}")).unwrap();
                Session::load(&p)
            }
            None => load(name, body),
        }
        .unwrap_err()
        .to_string();
        assert!(e.contains(want) && e.contains(name), "{name}: {e}");
    }
}
