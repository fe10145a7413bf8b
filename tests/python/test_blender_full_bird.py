"""The Blender extension's "Full bird (the other wing, body and tail)" import, headless in bpy on every
Blender line: the sample comes in as one 44-bone armature (body, the fitted right wing, its mirror
image as the left wing, a tail), the bones the fit did not place flagged, the fitted wing still on
joints.csv, each mirrored bone as long as its twin, and re-imports update the same armature in
place, with or without the option."""

import csv
import json
import re
import tomllib

import numpy as np
import pytest

from conftest import BLENDER_LINES, BONE_HEADS, ROOT, read_joints, run_blender_check
from test_bodies import read as read_obj
from test_gltf import read_body

SAMPLE = ROOT / "examples" / "sample"
FRAMES = [10, 42, 70]
WING = ["humerus", "forearm", "manus", *(f"p{k}" for k in range(1, 10)), *(f"s{k}" for k in range(1, 10))]


@pytest.fixture(scope="module", params=BLENDER_LINES)
def bird(request, tmp_path_factory):
    """What blender_full_bird_check.py reports on one Blender line."""
    line = request.param
    work = tmp_path_factory.mktemp(f"bird-{line}")
    return work, run_blender_check(line, "blender_full_bird_check.py", "BIRD", work, SAMPLE / "session.toml", work, *FRAMES)


def test_the_full_bird_is_one_armature_with_its_estimated_bones_flagged(bird):
    work, out = bird
    s = out["first"]
    assert s["import"] == ["FINISHED"] and s["armatures"] == ["wing"]
    assert len(s["bones"]) == 44 and "body" in s["bones"] and "tail" in s["bones"]
    assert set(s["bones"]) == {"body", "tail", *(f"{b}.{side}" for b in WING for side in "RL")}
    # Only what the fit did not place is flagged: the mirrored wing and the drawn tail.
    assert s["estimated"] == {**{f"{b}.L": "mirrored" for b in WING}, "tail": "drawn"}
    # The status of the markers is the fitted wing's alone.
    assert s["status"] == ["forearm.R", "humerus.R", "manus.R"]
    # A rig name finds the fitted bone, not its mirror image.
    assert s["rig_bones"] == {"body": "body", **{b: f"{b}.R" for b in WING}}
    assert "bird body" in s["objects"]
    note = s["full_bird"]
    assert "mirrored" in note and "drawn" in note and "none of them is measured" in note, note
    # The bird is exported outside the fit folder, which keeps only what its manifest lists (a
    # stray file there would make the next `wingfit run` refuse the folder).
    # (The rig's meshes are listed as meshes/NAME.obj.)
    listed = {f["name"].split("/")[0] for f in json.loads((work / "fit" / "manifest.json").read_text())["files"]}
    assert set(s["fit_files"]) == listed | {"manifest.json"}, s["fit_files"]


def test_the_fitted_wing_still_follows_joints_csv(bird):
    work, out = bird
    rows = read_joints(work / "fit" / "joints.csv")
    heads = out["first"]["heads"]
    worst = max(abs(heads[str(fr)][f"{bone}.R"][k] - rows[fr][joint][k]) for fr in FRAMES for bone, joint in BONE_HEADS for k in range(3))
    # The mirrored wing is elsewhere: across the body, not on top of the fitted one.
    apart = min(sum((heads[str(fr)][f"{bone}.R"][k] - heads[str(fr)][f"{bone}.L"][k]) ** 2 for k in range(3)) ** 0.5 for fr in FRAMES for bone, _ in BONE_HEADS)
    print(f"Blender {out['blender']}: the full bird's fitted heads within {worst:.2g} m of joints.csv; its two shoulders at least {apart * 1000:.1f} mm apart")
    assert worst < 1e-4, worst
    assert apart > 0.01, apart


def test_each_mirrored_bone_is_as_long_as_its_twin(bird):
    _, out = bird
    lengths = out["first"]["lengths"]
    worst = max(abs(lengths[f"{b}.L"] - lengths[f"{b}.R"]) for b in WING)
    assert worst < 1e-6, worst
    # Not the importer's guesses: the feathers are centimetres long, the tail too.
    assert min(lengths[f"{b}.L"] for b in WING) > 0.02 and lengths["tail"] > 0.02, lengths


def test_the_bone_collections_hold_both_wings(bird):
    _, out = bird
    c = out["first"]["collections"]
    assert c["body"] == ["body", "tail"]
    assert c["arm"] == sorted(f"{b}.{side}" for b in ("humerus", "forearm", "manus") for side in "RL")
    assert c["primaries"] == sorted(f"p{k}.{side}" for k in range(1, 10) for side in "RL")
    assert c["secondaries"] == sorted(f"s{k}.{side}" for k in range(1, 10) for side in "RL")


def test_re_imports_update_the_same_armature_in_place(bird):
    """The full bird again into the same fit folder, then the wing alone, then the full bird once
    more: the same armature each time, with the bones and flags of the import just made, and no
    `.001` copy of anything."""
    _, out = bird
    first = out["first"]
    for step in ("again", "wing_only", "bird_again"):
        s = out[step]
        assert s["import"] == ["FINISHED"] and s["same_armature"] and s["armatures"] == ["wing"], step
        # On 4.2 each marker's animation is an action of its own beside the take.
        assert s["actions"] == first["actions"] and "sample" in s["actions"], (step, s["actions"])
        suffixed = [n for n in s["objects"] + s["actions"] if re.search(r"\.\d{3}$", n)]
        assert not suffixed, (step, suffixed)
    for step in ("again", "bird_again"):
        s = out[step]
        for key in ("bones", "estimated", "collections", "objects", "full_bird", "rig_bones"):
            assert s[key] == first[key], (step, key)
    wing = out["wing_only"]
    assert len(wing["bones"]) == 22 and not any(b.endswith(".L") for b in wing["bones"]) and "tail" not in wing["bones"]
    assert wing["estimated"] == {} and wing["full_bird"] is None and "bird body" not in wing["objects"]
    assert wing["collections"]["body"] == ["body"] and wing["collections"]["arm"] == ["forearm.R", "humerus.R", "manus.R"]


def test_the_body_is_the_rigs_mesh_on_the_body_grown_with_the_arm(bird):
    """The rig's body OBJ (X forward, Y left, Z up, metres, from the midline level with the
    shoulders) as Blender poses it: rigid on body.csv's frame, its origin on the midline (the hip
    marker's mean place on the body's left axis) at the shoulder's mean place on the body, and
    grown by the fitted arm over the rig's. Every OBJ vertex is matched by one of Blender's."""
    work, out = bird
    fit = work / "fit"
    rig = tomllib.loads((fit / "rig.toml").read_text())
    obj = read_obj(fit / rig["meshes"]["body"])[0]
    report = json.loads((fit / "report.json").read_text())
    scale = sum(report["lengths_m"]) / sum(rig["bones"][b]["length"] for b in ("humerus", "forearm", "manus"))
    body = read_body(fit / "body.csv")
    markers = list(csv.DictReader(open(fit / "markers.csv")))
    rows = read_joints(fit / "joints.csv")

    def frame(k):
        return body[k]["reference"], np.array([body[k][n] for n in ("forward", "left", "up")])

    fitted = [k for k, r in enumerate(rows) if r is not None and all(np.isfinite(r["shoulder"]))]
    shoulder = np.mean([frame(k)[1] @ (np.array(rows[k]["shoulder"]) - frame(k)[0]) for k in fitted], axis=0)
    hips = [k for k in fitted if markers[k]["hip_x"] not in ("", "nan")]
    midline = np.mean([frame(k)[1][1] @ (np.array([float(markers[k][f"hip_{a}"]) for a in "xyz"]) - frame(k)[0]) for k in hips])
    origin = np.array([shoulder[0], midline, shoulder[2]])
    worst = 0.0
    for f in FRAMES:
        ref, axes = frame(f)
        want = ref + (origin + scale * obj) @ axes
        got = np.array(out["first"]["body"][str(f)])
        d = np.sqrt(((want[:, None, :] - got[None, :, :]) ** 2).sum(-1)).min(axis=1)
        worst = max(worst, d.max())
    print(f"Blender {out['blender']}: the body mesh ({len(obj)} vertices, grown x{scale:.3f}) within {worst:.2g} m of the rig's OBJ on body.csv")
    assert worst < 1e-4, worst
    assert 0.8 < scale < 1.25, scale
