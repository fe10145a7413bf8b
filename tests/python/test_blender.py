"""Blender (bpy, headless) imports wing.glb, wing.usda and the BVH export as one armature whose
bones follow joints.csv, and its cameras made from `wingfit cameras` project like the DLT.
Every case runs on every Blender line of the matrix (conftest.BLENDER_LINES: 4.2 LTS, 4.5 LTS,
5.0): the glTF and USD importers are what changes between lines."""

import csv
import json
import math
import subprocess

import pytest

from conftest import BLENDER_LINES, BONE_HEADS, ROOT, blender_python, posed_frames, read_joints, run_blender_check
from test_gltf import joint_heads, read_body, read_glb, run_capture

def blender_heads(line, work, path, first, frames):
    """What blender_heads.py reports for an export imported into one Blender line's bpy."""
    return run_blender_check(line, "blender_heads.py", "HEADS", work, path, 500, first, *frames)


@pytest.mark.parametrize("seed", [None, 2])
@pytest.mark.parametrize("name", ["wing.glb", "wing.usda", "wing.bvh"])
@pytest.mark.parametrize("line", BLENDER_LINES)
def test_blender_imports_one_armature_that_follows_the_fit(wingfit, tmp_path, line, seed, name):
    fit = run_capture(wingfit, tmp_path, seed)
    rows = read_joints(fit / "joints.csv")
    fitted = posed_frames(rows)
    frames = fitted[:: max(1, len(fitted) // 6)]
    if name == "wing.bvh":
        wingfit("export", fit, "--format", "bvh", "--out", fit / name)
    out = blender_heads(line, tmp_path, fit / name, fitted[0], frames)
    assert len(out["armatures"]) == 1, out["armatures"]
    worst = 0.0
    for f in frames:
        heads = out["heads"][str(f)]
        for bone, joint in BONE_HEADS:
            worst = max(worst, max(abs(heads[bone][k] - rows[f][joint][k]) for k in range(3)))
    assert worst < 1e-4, f"{name}: bone heads off by {worst} m"
    # The same skeleton in every format: the body, the arm and 18 feathers, with the side in the
    # name (USD's joint names have `_R`), each bone as long as the fit's.
    sep = "_" if name == "wing.usda" else "."
    assert len(out["names"]) == 22 and "body" in out["names"], out["names"]
    assert all(n == "body" or n.endswith(f"{sep}R") for n in out["names"]), out["names"]
    if name == "wing.bvh":
        # glTF and USD have no bone tails (the add-on sets the glb's lengths from its extras);
        # a BVH's End Sites are the tails.
        report = json.loads((fit / "report.json").read_text())
        for bone, want in zip(("humerus", "forearm"), report["lengths_m"]):
            assert abs(out["lengths"][f"{bone}.R"] - want) < 1e-4, (bone, out["lengths"][f"{bone}.R"], want)
        for f in report["feather_lengths"]:
            assert abs(out["lengths"][f"{f['feather']}.R"] - f["used_m"]) < 1e-4, f
    if name == "wing.glb":
        # The marker mesh rides on the armature: its vertices stay near the markers they stand for,
        # where a mesh left at its rest pose would be centimetres away in mid-stroke. Feather markers
        # sit 1-4 mm off their rigid feathers, and the s2 tip up to about 26 mm: it is a control
        # point of the curve, which the feather aims along, not at.
        with open(fit / "markers.csv") as f:
            mrows = list(csv.reader(f))
        mesh_markers = ["shoulder", "wrist", "manus", "p9_mid", "p9_tip", "p4_tip", "p4_mid", "s2_tip"]
        cols = [mrows[0].index(f"{m}_x") for m in mesh_markers]
        gaps = []
        for f in frames:
            if any(math.isnan(float(mrows[f + 1][c])) for c in cols):
                continue  # a vertex whose marker is hidden has nothing to be compared with
            measured = [[float(mrows[f + 1][c + k]) for k in range(3)] for c in cols]
            for v in out["marker_mesh"][str(f)]:
                gaps.append(min(sum((a - b) ** 2 for a, b in zip(v, m)) ** 0.5 for m in measured))
        assert len(gaps) >= 3 * 21, f"only {len(gaps)} vertices had their markers"
        gaps.sort()
        print(f"Blender {line}, {name} seed {seed}: marker mesh vertices from their markers, median {gaps[len(gaps) // 2] * 1000:.2f} mm, worst {gaps[-1] * 1000:.1f} mm")
        assert gaps[len(gaps) // 2] < 0.003 and gaps[-1] < 0.03, f"marker mesh vertices from their markers: median {gaps[len(gaps) // 2]} m, worst {gaps[-1]} m"


@pytest.mark.parametrize("name", ["bird.glb", "bird.bvh"])
@pytest.mark.parametrize("line", BLENDER_LINES)
def test_blender_imports_the_full_bird_as_one_armature(wingfit, tmp_path, line, name):
    """`--bilateral mirror`: both wings, the body and the tail in one armature; the fitted wing
    still on joints.csv, the other its reflection in the sagittal plane (float32 in Blender)."""
    fit = run_capture(wingfit, tmp_path, None)
    wingfit("export", fit, "--format", name.split(".")[1], "--bilateral", "mirror", "--out", fit / name)
    wingfit("export", fit, "--bilateral", "mirror", "--out", tmp_path / "extras.glb")
    midline = read_glb(tmp_path / "extras.glb")[0]["scenes"][0]["extras"]["full_bird"]["midline_left_m"]
    rows = read_joints(fit / "joints.csv")
    fitted = posed_frames(rows)
    frames = fitted[:: max(1, len(fitted) // 6)]
    out = blender_heads(line, tmp_path, fit / name, fitted[0], frames)
    assert len(out["armatures"]) == 1, out["armatures"]
    names = out["names"]
    assert len(names) == 44 and "body" in names and "tail" in names, names
    wing = [n for n in names if n.endswith(".R")]
    assert len(wing) == 21 and all(n[:-2] + ".L" in names for n in wing), names
    body = read_body(fit / "body.csv")
    worst_fit, worst_mirror = 0.0, 0.0
    for fr in frames:
        heads = out["heads"][str(fr)]
        for bone, joint in BONE_HEADS:
            worst_fit = max(worst_fit, max(abs(heads[bone][k] - rows[fr][joint][k]) for k in range(3)))
        left = body[fr]["left"]
        o = body[fr]["reference"] + midline * left
        every = out["all_heads"][str(fr)]
        for n in wing:
            r, l = every[n], every[n[:-2] + ".L"]
            d = sum((r[k] - o[k]) * left[k] for k in range(3))
            worst_mirror = max(worst_mirror, max(abs(r[k] - 2 * d * left[k] - l[k]) for k in range(3)))
    print(f"Blender {out['blender']}, {name}: fitted heads within {worst_fit:.1e} m of joints.csv, mirrored heads within {worst_mirror:.1e} m of the reflection")
    assert worst_fit < 1e-4 and worst_mirror < 1e-5, (worst_fit, worst_mirror)


@pytest.mark.parametrize("line", BLENDER_LINES)
def test_blender_cameras_project_like_the_dlt(wingfit, tmp_path, line):
    """Blender cameras made from `wingfit cameras` see the starling's calibration points where the
    DLT does."""
    import numpy as np

    from starling_cameras import coefficients_and_points, dlt_corner_pixels, write_session

    py = blender_python(line)
    cams = json.loads(wingfit("cameras", write_session(tmp_path), "--json").stdout)
    coefs, pts = coefficients_and_points()
    (tmp_path / "pts.json").write_text(json.dumps(pts.tolist()))
    for k, c in enumerate(cams):
        (tmp_path / "cam.json").write_text(json.dumps(c))
        p = subprocess.run(
            [str(py), str(ROOT / "tests" / "python" / "blender_camera_project.py"), str(tmp_path / "cam.json"), str(tmp_path / "pts.json")],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert p.returncode == 0, p.stderr[-2000:]
        got = json.loads(next(l for l in p.stdout.splitlines() if l.startswith("PIXELS "))[7:])
        h = c["image_size"][1]
        worst = max(float(np.hypot(u - uc, v - vc)) for x, (u, v) in zip(pts, got) for uc, vc in [dlt_corner_pixels(coefs[:, k], x, h)])
        assert worst < 0.05, f"camera {k + 1}: Blender camera {worst} px from the DLT"


@pytest.mark.parametrize("line", BLENDER_LINES)
def test_blender_plays_reduced_keys_as_the_spec_does(wingfit, tmp_path, line):
    """--max-error stores the reduced rotation keys as normalized 16-bit integers; Blender's importer
    must decode them (c / 32767) and play the keys left as the glTF spec does."""
    py = blender_python(line)
    fit = run_capture(wingfit, tmp_path, None)
    glb = tmp_path / "reduced.glb"
    wingfit("export", fit, "--out", glb, "--max-error", 0.5)
    doc, binary = read_glb(glb)
    assert any(a.get("normalized") and a["componentType"] == 5122 for a in doc["accessors"])
    frames = posed_frames(read_joints(fit / "joints.csv"))
    p = subprocess.run(
        [str(py), str(ROOT / "tests" / "python" / "blender_bones.py"), str(glb), "500", str(frames[0]), str(frames[-1])],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    line = next(l for l in p.stdout.splitlines() if l.startswith("BONES "))
    bones = json.loads(line[len("BONES ") :])
    worst = 0.0
    for f in frames:
        for name, (x, y, z) in joint_heads(doc, binary, f / 500).items():
            # Blender turns glTF's Y up into its Z up: (x, y, z) -> (x, -z, y).
            head = (x, -z, y)
            worst = max(worst, max(abs(bones[str(f)][name][0][k] - head[k]) for k in range(3)))
    print(f"reduced glb in Blender: bone heads {worst * 1e3:.4f} mm from the spec's playback")
    # Blender interpolates a quaternion's components and normalises (nlerp) where the spec slerps:
    # 0.043 mm at most on the sample (the same check on the full-rate glb: 0.0001 mm). Keys read as
    # integers rather than c / 32767 would be centimetres off.
    assert worst < 1e-4, f"bone heads off by {worst * 1e3} mm"
