"""The Blender extension, headless in bpy: installed from a zip of its folder, it imports the
bundled sample; the rig follows joints.csv, the renders from camera 1 land where the binary
projects, the wing agrees with `wingfit overlay`'s mask, tracks round-trip through xypts, user
mistakes come back as the binary's message, and a second import of the session updates it in place
under the animator's own layers.

Every test runs on every Blender line of the matrix (conftest.BLENDER_LINES: 4.2 LTS, 4.5 LTS,
5.0). The checks come from one Blender process per line, so a subset on the older lines would
save almost nothing: the whole set costs about a minute a line."""

import csv
import json
import math
import re

import numpy as np
import pytest
from PIL import Image

from conftest import BLENDER_LINES, BONE_HEADS, ROOT, read_joints, run_blender_check
from test_gltf import validate
from test_overlay import xypts

SAMPLE = ROOT / "examples" / "sample"
FRAMES = [10, 30, 42, 70]


def version(text):
    return tuple(int(k) for k in text.split("."))


def test_the_manifest_claims_the_lines_tested():
    """The manifest's range runs from the oldest Blender line the suite installs to the end of the
    newest (blender_version_max is exclusive): no untested line outside it, no tested one left out."""
    import tomllib

    m = tomllib.loads((ROOT / "blender_addon" / "blender_manifest.toml").read_text())
    oldest, newest = version(BLENDER_LINES[0]), version(BLENDER_LINES[-1])
    assert version(m["blender_version_min"]) == (*oldest, 0), (m["blender_version_min"], BLENDER_LINES)
    assert version(m["blender_version_max"]) == (newest[0], newest[1] + 1, 0), (m["blender_version_max"], BLENDER_LINES)


def test_each_line_has_its_exact_bpy():
    """run_all.sh installs one venv per requirements-blender-LINE.txt: there is one per tested line,
    and each pins that line's bpy exactly."""
    files = {p.stem[len("requirements-blender-") :]: p for p in (ROOT / "tests" / "python").glob("requirements-blender-*.txt")}
    assert sorted(files) == sorted(BLENDER_LINES)
    for line, path in files.items():
        pins = [l.strip() for l in path.read_text().splitlines() if l.startswith("bpy")]
        assert len(pins) == 1 and pins[0].startswith(f"bpy=={line}."), (path.name, pins)


@pytest.fixture(scope="module", params=BLENDER_LINES)
def addon(request, tmp_path_factory):
    """What blender_addon_check.py reports on one Blender line, run once per line."""
    line = request.param
    work = tmp_path_factory.mktemp(f"addon-{line}")
    return work, run_blender_check(line, "blender_addon_check.py", "ADDON", work, SAMPLE / "session.toml", work, *FRAMES)


def points(wingfit, work, frames):
    """The binary's own projection of the fit into camera 1 (side), and its wing masks."""
    a, b = min(frames), max(frames)
    wingfit("overlay", SAMPLE / "session.toml", "--fit", work / "fit", "--camera", "side", "--out", work / "binary", "--frames", f"{a}..{b}", "--points", "--mask", "--no-footage")
    with open(work / "binary" / "side_points.csv") as f:
        rows = {int(r["frame"]): r for r in csv.DictReader(f)}
    return rows


def alpha(path):
    return np.asarray(Image.open(path).convert("RGBA"), dtype=np.float64)[..., 3] / 255


def test_the_import_builds_the_capture_scene(addon):
    work, out = addon
    assert out["module"].endswith("wingfit") and out["import"] == ["FINISHED"]
    assert out["scene"]["fps"] == 500 and (out["scene"]["start"], out["scene"]["end"]) == (0, 99)
    assert "500" in out["scene"]["time"]
    assert out["armatures"] == ["wing"]
    assert out["cameras"] == {"side": [1280, 1024], "rear": [1280, 1024]}
    # Camera 1's render came out at its own resolution.
    assert out["render_resolution"] == [1280, 1024]
    # A camera's own resolution is applied when it becomes the scene's camera.
    assert out["resolution_after_switch"] == [640, 512]
    assert out["resolution_after_switch_back"] == [1280, 1024]
    worst = worst_head_error(out["heads"], work / "fit" / "joints.csv")
    assert worst < 1e-4, f"bone heads off by {worst} m"


def worst_head_error(heads, joints_csv):
    rows = read_joints(joints_csv)
    return max(abs(heads[str(fr)][bone][k] - rows[fr][joint][k]) for fr in FRAMES for bone, joint in BONE_HEADS for k in range(3))


def test_bones_carry_their_joints_status(addon):
    """Each arm bone says whether the markers placed its ends: runs over the take, and a keyed
    `wingfit_status` (0 fitted, 1 carried, 2 unfitted), the less measured of its two ends."""
    work, out = addon
    rows = read_joints(work / "fit" / "joints.csv")
    codes = out["status_codes"]
    assert codes == {"fitted": 0, "carried": 1, "unfitted": 2}
    ends = {"humerus": ("shoulder", "elbow"), "forearm": ("elbow", "wrist"), "manus": ("wrist", "manus_tip")}
    for bone, (head, tail) in ends.items():
        want = {r["frame"]: max(r["status"][head], r["status"][tail], key=codes.__getitem__) for r in rows}
        got = {f: s for a, b, s in out["bone_status_runs"][bone] for f in range(a, b + 1)}
        assert got == want, bone
        for fr in FRAMES:
            assert out["bone_status"][str(fr)][bone] == codes[want[fr]], (bone, fr)
    assert out["gapped_bone_status_runs"] == {
        "humerus": [[0, 2, "fitted"], [3, 4, "carried"], [5, 5, "fitted"]],
        "forearm": [[0, 2, "fitted"], [3, 4, "carried"], [5, 5, "fitted"]],
        "manus": [[0, 4, "fitted"], [5, 5, "unfitted"]],
    }


def test_markers_carry_their_provenance(addon):
    work, out = addon
    with open(work / "fit" / "markers.csv") as f:
        rows = list(csv.DictReader(f))
    for name, runs in out["markers"].items():
        landmark = name[len("marker ") :]
        got = {f: p for a, b, p in runs for f in range(a, b + 1)}
        want = {int(r["frame"]): r[f"{landmark}_provenance"] for r in rows if r[f"{landmark}_provenance"] != "missing"}
        assert got == want, landmark
        for fr in FRAMES:
            assert out["filled"][str(fr)][name] == int(want.get(fr) == "filled"), (landmark, fr)
    assert any(p == "filled" for runs in out["markers"].values() for _, _, p in runs)


def test_rendered_markers_and_bones_land_on_the_binarys_projection(addon, wingfit):
    work, out = addon
    proj = points(wingfit, work, FRAMES)
    dot_errors, bone_worst, along_misses = [], 0.0, 0
    for fr in FRAMES:
        row = proj[fr]
        # Marker dots: the centroid of each dot far enough from the others.
        a = alpha(work / "dots" / f"side_{fr:05d}.png")
        centres = {k[len("marker_") : -2]: (float(row[k]), float(row[k[:-2] + "_v"])) for k in row if k.startswith("marker_") and k.endswith("_u") and row[k]}
        for name, (u, v) in centres.items():
            if any(math.hypot(u - x, v - y) < 8 for n, (x, y) in centres.items() if n != name):
                continue
            i0, j0 = int(round(u)), int(round(v))
            win = a[j0 - 4 : j0 + 5, i0 - 4 : i0 + 5]
            jj, ii = np.mgrid[j0 - 4 : j0 + 5, i0 - 4 : i0 + 5]
            assert win.sum() > 0.5, f"frame {fr}: no dot rendered for {name}"
            dot_errors.append(math.hypot((win * ii).sum() / win.sum() - u, (win * jj).sum() / win.sum() - v))
        # Bones: every rendered pixel near a projected bone (within its radius and 1 px), and every
        # projected bone covered by rendered pixels along its length.
        a = alpha(work / "bones" / f"side_{fr:05d}.png")
        joints = [(float(row[f"{j}_u"]), float(row[f"{j}_v"])) for j in ("shoulder", "elbow", "wrist", "manus_tip")]
        segments = list(zip(joints, joints[1:]))
        js, is_ = np.nonzero(a > 0.5)

        def distance(x, y):
            best = math.inf
            for (x0, y0), (x1, y1) in segments:
                dx, dy = x1 - x0, y1 - y0
                t = min(1, max(0, ((x - x0) * dx + (y - y0) * dy) / (dx * dx + dy * dy)))
                best = min(best, math.hypot(x - x0 - t * dx, y - y0 - t * dy))
            return best

        bone_worst = max(bone_worst, max(distance(i, j) for i, j in zip(is_, js)))
        for (x0, y0), (x1, y1) in segments:
            for t in np.linspace(0.2, 0.8, 7):
                x, y = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
                if a[int(round(y)) - 1 : int(round(y)) + 2, int(round(x)) - 1 : int(round(x)) + 2].max() == 0:
                    along_misses += 1
    print(f"Blender {out['blender']} render vs wingfit projection: {len(dot_errors)} dots, worst {max(dot_errors):.3f} px; bone pixels within {bone_worst:.2f} px of the projected bones")
    assert len(dot_errors) >= 8 and max(dot_errors) < 1.0
    # The rods are 1.0 to 1.5 mm in radius, about a pixel at the side camera's distance.
    assert bone_worst < 1.0 + 1.5, bone_worst
    assert along_misses == 0


def test_blender_and_wingfit_agree_on_the_wing(addon, wingfit):
    work, out = addon
    points(wingfit, work, FRAMES)
    for fr in FRAMES:
        blender = alpha(work / "surface" / f"side_{fr:05d}.png")
        ours = np.asarray(Image.open(work / "binary" / f"side_mask_{fr:05d}.png"), dtype=np.float64) / 255
        iou = np.minimum(blender, ours).sum() / np.maximum(blender, ours).sum()
        print(f"Blender {out['blender']}, frame {fr}: Blender's wing surface vs wingfit's mask, IoU {iou:.3f}")
        assert iou >= 0.9, (fr, iou)


def test_the_composite_shows_the_footage_of_the_same_frame(addon):
    """Where nothing was drawn over it and the footage changes from frame to frame, the composite
    is the footage of its own frame, not of a neighbour."""
    work, out = addon
    for fr in FRAMES:
        comp = np.asarray(Image.open(work / "composite" / f"side_{fr:05d}.png").convert("L"), dtype=np.float64)
        drawn = sum(alpha(work / layer / f"side_{fr:05d}.png") for layer in ("dots", "bones", "feathers"))
        footage = [np.asarray(Image.open(SAMPLE / "footage" / "side" / f"{k:05d}.png"), dtype=np.float64) for k in (fr - 1, fr, fr + 1)]
        moving = (drawn == 0) & ((np.abs(footage[0] - footage[1]) > 8) | (np.abs(footage[2] - footage[1]) > 8))
        same = [float((np.abs(comp - f)[moving] <= 1).mean()) for f in footage]
        print(f"Blender {out['blender']}, frame {fr}: {moving.sum()} undrawn pixels where the footage moves; the composite matches frames f-1, f, f+1 in {same[0]:.3f}, {same[1]:.3f}, {same[2]:.3f} of them")
        assert moving.sum() > 50 and same[1] > 0.99 and max(same[0], same[2]) < 0.7, (fr, moving.sum(), same)


def test_bones_are_as_long_as_their_limbs_and_feathers(addon):
    """glTF has no bone tails: the importer guessed 4 mm forearms. Each arm bone is now as long as
    the fit's bone and each feather bone as long as the feather the fit used; no bone has the
    importer's icosphere shape, and its hidden collection is not made."""
    work, out = addon
    report = json.loads((work / "fit" / "report.json").read_text())
    lengths = out["bone_lengths"]
    bones = dict(zip(("humerus.R", "forearm.R", "manus.R"), report["lengths_m"]))
    for bone in ("humerus.R", "forearm.R"):
        assert abs(lengths[bone] - bones[bone]) < 1e-4, (bone, lengths[bone], bones[bone])
    feathers = {f"{f['feather']}.R": f["used_m"] for f in report["feather_lengths"]}
    assert len(feathers) == 18
    worst = max(abs(lengths[name] - used) for name, used in feathers.items())
    assert worst < 1e-4, worst
    # The body bone has no length of its own: it is drawn as long as the humerus.
    assert abs(lengths["body"] - bones["humerus.R"]) < 1e-4, lengths["body"]
    assert out["custom_shapes"] == [] and "glTF_not_exported" not in out["collections"]
    # Bone collections an animator can show and hide: the body, the arm and each feather tract,
    # with the side in every wing bone's name for Blender's mirror tools.
    c = out["bone_collections"]
    assert c["body"] == ["body"] and c["arm"] == ["forearm.R", "humerus.R", "manus.R"], c
    assert c["primaries"] == sorted(f"p{k}.R" for k in range(1, 10)), c
    assert c["secondaries"] == sorted(f"s{k}.R" for k in range(1, 10)), c
    assert out["rig_bones"]["humerus"] == "humerus.R" and out["rig_bones"]["p1"] == "p1.R"


def test_the_rest_pose_is_a_spread_wing_at_the_origin_in_body_axes(addon):
    """Not a frame of the take out in the capture volume: the body bone's head at the origin
    pointing forward (+X) with +Z up, the right wing's arm straight out along -Y (the body's
    right) with its dorsal +Z up, each feather on its bone pointing back (-X) more than out, and
    the body bone the root of every other."""
    work, out = addon
    rest = out["rest"]
    body = rest["body"]
    assert body["parent"] is None and all(b["parent"] is not None for n, b in rest.items() if n != "body")
    assert np.allclose(body["head"], 0, atol=1e-7), body["head"]
    # Blender keeps bone matrices in float32.
    assert np.allclose(body["y"], [1, 0, 0], atol=1e-6) and np.allclose(body["z"], [0, 0, 1], atol=1e-6), body
    for bone in ("humerus.R", "forearm.R", "manus.R"):
        assert np.allclose(rest[bone]["y"], [0, -1, 0], atol=1e-6), (bone, rest[bone])
        assert np.allclose(rest[bone]["z"], [0, 0, 1], atol=1e-6), (bone, rest[bone])
    # The shoulder stands where it sits on the body, within a few centimetres of the origin, on the
    # right; the elbow one humerus further out.
    shoulder, elbow = np.array(rest["humerus.R"]["head"]), np.array(rest["forearm.R"]["head"])
    assert np.linalg.norm(shoulder) < 0.05 and shoulder[1] <= 0, shoulder
    report = json.loads((work / "fit" / "report.json").read_text())
    assert abs(np.linalg.norm(elbow - shoulder) - report["lengths_m"][0]) < 1e-4
    # The feathers fan in the wing's plane from straight back (s9, the innermost) to 75 degrees
    # out (p9), in the order they insert along the arm.
    order = [f"s{k}.R" for k in range(9, 0, -1)] + [f"p{k}.R" for k in range(1, 10)]
    turns = []
    for f in order:
        y = np.array(rest[f]["y"])
        assert abs(y[2]) < 1e-6 and np.allclose(rest[f]["z"], [0, 0, 1], atol=1e-6), (f, rest[f])
        turns.append(math.degrees(math.atan2(-y[1], -y[0])))
    print(f"Blender {out['blender']}: at rest the feathers turn out from straight back by " + " ".join(f"{t:.0f}" for t in turns) + " degrees (s9 .. s1, p1 .. p9)")
    assert abs(turns[0]) < 1e-3 and abs(turns[-1] - 75) < 1e-3 and all(b > a for a, b in zip(turns, turns[1:])), turns


def assert_take_and_wingbeats(nla, markers, cycles):
    """One strip for the take on track "wingfit take", named after the session; one strip per
    report.json cycle on the muted "wingfit cycles"; timeline markers at each cycle's start,
    downstroke end and end."""
    assert cycles, "the sample has a full wingbeat"
    tracks = {t["name"]: t for t in nla["tracks"]}
    (take,) = tracks["wingfit take"]["strips"]
    assert take["name"] == "sample" and take["action"] == "sample" and not tracks["wingfit take"]["mute"]
    assert take["frame"][0] == 0 and take["frame"][1] >= 99
    strips = tracks["wingfit cycles"]["strips"]
    assert tracks["wingfit cycles"]["mute"] and len(strips) == len(cycles)
    for s, c in zip(strips, cycles):
        assert s["name"] == f"sample cycle {c['cycle']}" and s["action"] == "sample"
        assert s["frame"] == [c["start_frame"], c["end_frame"]] and s["action_frames"] == [c["start_frame"], c["end_frame"]]
    expected = sorted(
        [f"wingfit cycle {c['cycle']} {label}", c[key]]
        for c in cycles
        for label, key in (("start", "start_frame"), ("downstroke end", "bottom_frame"), ("end", "end_frame"))
    )
    assert markers == expected


def test_the_take_and_each_wingbeat_are_nla_strips_with_markers(addon):
    """The take and each report.json cycle as strips, with the armature's action slot left free
    for the animator's layers."""
    work, out = addon
    cycles = json.loads((work / "fit" / "report.json").read_text())["wingbeats"]["cycles"]
    nla = out["nla"]
    assert nla["active_action"] is None
    assert [t["name"] for t in nla["tracks"]] == ["wingfit cycles", "wingfit take"]
    assert_take_and_wingbeats(nla, out["timeline_markers"], cycles)


def test_a_second_import_updates_the_session_under_the_animators_layers(addon):
    """After hand edits on two layers of the animator's own (a track "my edits" with a strip
    keying p9's rotation, and an action "my tweak" in the armature's slot keying s1's), the
    sample imported again, fitted with the analytic solver this time, updates the session in
    place: the same objects (the armature itself, not a copy), actions, collections, cameras,
    meshes and images, none with a `.001`; the take's strips and markers follow the new fit's
    report.json; both layers keep their keys, their place above the take and their hold on their
    bones; the bone heads and lengths follow the new fit, not the first."""
    work, out = addon
    r = out["reimport"]
    assert r["import"] == ["FINISHED"] and r["fit"] == str(work / "refit")
    before, after = r["before"], r["after"]
    assert after == before, {k: (before[k], after[k]) for k in before if before[k] != after[k]}
    # Images are left out: the two cameras' footage both start with a 00000.png.
    suffixed = [n for kind, names in after.items() if kind != "images" for n in names if re.search(r"\.\d{3}$", n)]
    assert not suffixed, suffixed
    assert {"sample", "my edits", "my tweak"} <= set(after["actions"])
    assert r["wing_is_the_same_object"] and r["markers"] == len(out["markers"])
    assert r["scene_camera_after"] == r["scene_camera"]

    nla = r["nla"]
    assert nla["active_action"] == "my tweak"
    assert [t["name"] for t in nla["tracks"]] == ["wingfit cycles", "wingfit take", "my edits"]
    (edit,) = nla["tracks"][2]["strips"]
    assert edit["action"] == "my edits" and edit["frame"] == [10, 40]
    cycles = json.loads((work / "refit" / "report.json").read_text())["wingbeats"]["cycles"]
    assert_take_and_wingbeats(nla, r["timeline_markers"], cycles)

    assert r["layers_after"] == r["layers_before"]
    keys = r["layers_after"]["keys"]
    assert {(path, i) for path, i, _ in keys["my edits"]} == {('pose.bones["p9.R"].rotation_quaternion', i) for i in range(4)}
    assert {(path, i) for path, i, _ in keys["my tweak"]} == {('pose.bones["s1.R"].rotation_quaternion', i) for i in range(4)}
    assert np.allclose(r["layers_after"]["posed"]["p9.R"], [0.9, 0.3, 0, 0], atol=1e-6)
    assert np.allclose(r["layers_after"]["posed"]["s1.R"], [0.7, 0, 0, 0.5], atol=1e-6)

    # The two fits' heads are several times the tolerance apart, so the heads tell which one plays.
    apart = worst_head_error(r["heads"], work / "fit" / "joints.csv")
    worst = worst_head_error(r["heads"], work / "refit" / "joints.csv")
    print(f"Blender {out['blender']}: after the re-import the bone heads are within {worst:.2g} m of the new fit's joints.csv ({apart:.2g} m from the first fit's)")
    assert worst < 1e-4 and apart > 5e-4, (worst, apart)
    lengths = json.loads((work / "refit" / "report.json").read_text())["lengths_m"]
    for bone, length in zip(("humerus.R", "forearm.R"), lengths):
        assert abs(r["bone_lengths"][bone] - length) < 1e-4, (bone, r["bone_lengths"][bone], length)


def test_the_overlay_render_leaves_the_scene_as_it_was(addon):
    """The animator's engine, view transform, film, camera, output path, frame, compositor
    (5.0's node group, or 4.x's tree in the scene) and image size are all theirs again after the
    overlay render, no scene or node group of the overlay's is left, and the next scene update
    keeps their image size (the camera's own size is applied only when the camera changes)."""
    _, out = addon
    kept = out["scene_kept"]
    assert set(kept["before"]) == set(kept["after"])
    changed = {k: (kept["before"][k], kept["after"][k]) for k in kept["before"] if kept["before"][k] != kept["after"][k]}
    assert not changed, changed
    # The settings were the animator's, not the overlay's: EEVEE (BLENDER_EEVEE_NEXT up to 4.5),
    # the rear camera where the overlay renders from the side.
    assert kept["before"]["render.engine"].startswith("BLENDER_EEVEE") and 'Object("camera rear")' in kept["before"]["camera"]
    assert kept["before"]["render.use_compositing"] == "False"
    assert out["resolution_kept_after_update"] == [1000, 800]


def test_a_preview_at_a_quarter_size_scales_the_footage(addon):
    """At 25% the composite is a quarter of the camera's size and shows the whole footage frame
    (scaled), not its centre: it matches the full-size composite shrunk to the same size."""
    work, out = addon
    assert out["percentage_kept"] == 25
    fr = FRAMES[2]
    small = Image.open(out["preview"][0]).convert("L")
    assert small.size == (320, 256), small.size
    full = Image.open(work / "composite" / f"side_{fr:05d}.png").convert("L").resize(small.size, Image.BILINEAR)
    a, b = (np.asarray(i, dtype=np.float64) for i in (small, full))
    # Compared where either image shows more than the footage's flat background: a centre crop
    # (the footage unscaled) differs there by 75 grey levels on average; the scaled footage by 20
    # (the wing's thin lines, drawn at a quarter size, are not the full-size ones shrunk).
    background = np.median(b)
    shown = (a > background + 8) | (b > background + 8)
    diff = np.abs(a - b)[shown]
    print(f"Blender {out['blender']}: 25% preview against the full composite shrunk: {shown.sum()} pixels show the bird or the wing, mean difference {diff.mean():.2f} grey levels")
    assert shown.sum() > 100 and diff.mean() < 40, (shown.sum(), diff.mean())


def test_export_writes_a_valid_looping_clip(addon):
    """The clip is the binary's export of the fit, and the dialog says plainly that Blender edits
    are not in it."""
    work, out = addon
    assert out["export"] == ["FINISHED"]
    assert "the fit as wingfit computed it" in out["export_description"] and "not the scene" in out["export_description"]
    issues = validate(work / "loop.glb")["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]


def test_tracks_round_trip_through_xypts(addon):
    work, out = addon
    assert out["clip_size"] == [1280, 1024] and out["tracks_in"] == 10
    # Tracks -> xypts -> tracks is exact.
    assert out["tracks_round_trip"]["markers"] > 500
    assert out["tracks_round_trip"]["worst_co_difference"] == 0.0
    # xypts -> tracks -> xypts keeps the sub-pixel values to Blender's float32 precision.
    a, b = xypts(SAMPLE / "trial_xypts.csv"), xypts(out["tracks_xypts"])
    worst = max(math.hypot(p[0] - q[0], p[1] - q[1]) for (name, cam), t in a.items() if cam == 1 for p, q in zip(t, b[(name, 1)]) if p is not None)
    assert all((p is None) == (q is None) for (name, cam), t in a.items() if cam == 1 for p, q in zip(t, b[(name, 1)]))
    assert worst < 1e-3, worst


def test_user_mistakes_are_reports_with_the_binarys_message(addon):
    _, out = addon
    e = out["errors"]
    assert "/nonexistent/wingfit" in e["missing binary"] and "Traceback" not in e["missing binary"]
    assert "bad_session.toml" in e["bad session"] and "Traceback" not in e["bad session"]
