"""wing.usda opened with Pixar's usd-core: metadata, validation, UsdSkel's joint world transforms
against joints.csv, and the skinned wing surface against feathers.csv."""

import csv
import json

import pytest
import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdShade, UsdSkel, UsdValidation, Vt

from conftest import BONE_HEADS, JOINTS, ROOT, exported, posed_frames, read_joints
from test_gltf import run_capture, with_gaps


def check_joint_status(stage, rows):
    """The SkelAnimation's customData `joint_status`: per joint, runs of frames (first, last,
    status) that say what joints.csv's status columns say."""
    data = stage.GetPrimAtPath("/Wing/Skeleton/Motion").GetCustomData()["joint_status"]
    assert sorted(data) == sorted(JOINTS)
    for j in JOINTS:
        d = data[j]
        assert len(d["first"]) == len(d["last"]) == len(d["status"])
        got = {f: s for a, b, s in zip(d["first"], d["last"], d["status"]) for f in range(a, b + 1)}
        assert got == {r["frame"]: r["status"][j] for r in rows}, j
    return data


def twice_authored(path):
    """Properties a prim of the usda text authors more than once, as (prim, property): the text
    format takes the last without a word, so a writer that says one thing twice goes unseen. A
    prim's properties are the lines one indent (4 spaces) inside its `def`."""
    prims, twice = [], []
    for line in open(path):
        text, indent = line.strip(), len(line) - len(line.lstrip())
        if text.startswith("def "):
            prims.append((text.split('"')[1], indent, set()))
        elif prims and text == "}" and indent == prims[-1][1]:
            prims.pop()
        elif prims and indent == prims[-1][1] + 4 and " = " in text:
            name, _, seen = prims[-1]
            prop = text.split(" = ")[0].split()[-1]
            if prop in seen:
                twice.append((name, prop))
            seen.add(prop)
    return twice


@pytest.mark.parametrize("seed", [None, 2, 3])
def test_usda_opens_validates_and_follows_the_fit(wingfit, tmp_path, seed):
    fit = run_capture(wingfit, tmp_path, seed)
    stage = Usd.Stage.Open(str(fit / "wing.usda"))
    assert stage.GetDefaultPrim().GetPath() == "/Wing"
    assert UsdGeom.GetStageUpAxis(stage) == "Z"
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == 500 and stage.GetFramesPerSecond() == 500

    registry = UsdValidation.ValidationRegistry()
    errors = UsdValidation.ValidationContext(registry.GetOrLoadAllValidators()).Validate(stage)
    assert not errors, [(e.GetName(), e.GetMessage()) for e in errors]
    assert not twice_authored(fit / "wing.usda")

    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(stage.GetPrimAtPath("/Wing")), Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Wing/Skeleton")))
    names = [str(j).split("/")[-1] for j in query.GetJointOrder()]
    rows = read_joints(fit / "joints.csv")
    fitted = posed_frames(rows)
    check_joint_status(stage, rows)
    worst = 0.0
    for frame in fitted[:: max(1, len(fitted) // 7)]:
        xf = query.ComputeJointWorldTransforms(UsdGeom.XformCache(Usd.TimeCode(frame)))
        for name, joint in BONE_HEADS:
            t = xf[names.index(exported(name, sep="_"))].ExtractTranslation()
            worst = max(worst, max(abs(t[k] - rows[frame][joint][k]) for k in range(3)))
    assert worst < 1e-5, f"joint world positions off by {worst} m"

    # The wing surface, skinned by UsdSkel, carries the fitted feather tips of feathers.csv.
    root = UsdSkel.Root(stage.GetPrimAtPath("/Wing"))
    binding = next(b for b in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate))
    surface = next(t for t in binding.GetSkinningTargets() if t.GetPrim().GetName() == "WingSurface")
    with open(fit / "feathers.csv") as f:
        tips = [[float(v) for v in r[2:]] for r in list(csv.reader(f))[1:]]
    checked, worst = 0, 0.0
    for frame in fitted[:: max(1, len(fitted) // 5)]:
        if tips[frame][0] != tips[frame][0]:
            continue  # feathers not fitted in this frame
        t = Usd.TimeCode(frame)
        pts = Vt.Vec3fArray(UsdGeom.Mesh(surface.GetPrim()).GetPointsAttr().Get(t))
        assert surface.ComputeSkinnedPoints(query.ComputeSkinningTransforms(t), pts, t)
        p = np.array(pts)
        for tip in np.array(tips[frame]).reshape(-1, 3):
            worst = max(worst, float(np.min(np.linalg.norm(p - tip, axis=1))))
        checked += 1
    print(f"seed {seed}: skinned wing surface, feather tips within {worst:.1e} m of feathers.csv over {checked} frames")
    assert checked >= 3 and worst < 1e-5, (checked, worst)

    # Every mesh is bound to a UsdPreviewSurface material, as the glb's meshes have theirs.
    for name in ("Bones", "Feathers", "WingSurface", "MarkerMesh"):
        prim = stage.GetPrimAtPath(f"/Wing/{name}")
        material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
        assert material, name
        shader = material.ComputeSurfaceSource()[0]
        assert shader.GetIdAttr().Get() == "UsdPreviewSurface", name
        assert shader.GetInput("diffuseColor").Get() is not None, name

    # The marker mesh: eight points, seven triangles, glued to the markers of markers.csv.
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Wing/MarkerMesh"))
    assert len(mesh.GetFaceVertexCountsAttr().Get()) == 7
    with open(fit / "markers.csv") as f:
        table = list(csv.reader(f))
    header = table[0]
    order = [str(t) for t in mesh.GetPrim().GetAttribute("wingfit:vertices").Get()]
    frame = mesh.GetPointsAttr().GetTimeSamples()[0]
    got = mesh.GetPointsAttr().Get(frame)
    for k, name in enumerate(order):
        col = header.index(f"{name}_x")
        want = [float(v) for v in table[1 + int(frame)][col : col + 3]]
        assert max(abs(got[k][i] - want[i]) for i in range(3)) < 1e-6

    points = UsdGeom.Points(stage.GetPrimAtPath("/Wing/Markers"))
    provenance = UsdGeom.PrimvarsAPI(points).GetPrimvar("provenance")
    for frame in (0, fitted[-1]):
        pts = points.GetPointsAttr().Get(frame)
        flags = provenance.Get(frame)
        assert len(pts) == len(flags) > 0
        assert set(flags) <= {"measured", "smoothed", "filled"}


@pytest.mark.parametrize("seed", [None, 2])
def test_usda_cameras_see_the_markers_where_the_dlt_does(wingfit, tmp_path, seed):
    fit = run_capture(wingfit, tmp_path, seed)
    stage = Usd.Stage.Open(str(fit / "wing.usda"))
    cams = [p for p in stage.Traverse() if p.IsA(UsdGeom.Camera)]
    info = json.loads((fit / "cameras.json").read_text())
    assert [c.GetName() for c in cams] == [c["name"] for c in info]
    sample = ROOT / "examples" / "sample"
    src = sample if seed is None else tmp_path / "cap"
    coefs = np.array([[float(v) for v in r] for r in csv.reader(open(src / "cal_dltCoefs.csv"))])
    with open(src / "truth_xyzpts.csv") as f:
        pts = [[float(v) for v in r] for r in list(csv.reader(f))[1:]]
    points = [r[k : k + 3] for r in pts[::10] for k in range(0, len(r), 3)]
    for k, prim in enumerate(cams):
        w, h = info[k]["image_size"]
        frustum = UsdGeom.Camera(prim).GetCamera(Usd.TimeCode.Default()).frustum
        view, proj = frustum.ComputeViewMatrix(), frustum.ComputeProjectionMatrix()
        L = coefs[:, k]
        worst = 0.0
        for x in points:
            q = proj.Transform(view.Transform(Gf.Vec3d(*x)))
            u, v = (q[0] + 1) / 2 * w, (1 - q[1]) / 2 * h
            den = L[8] * x[0] + L[9] * x[1] + L[10] * x[2] + 1
            # wingfit synth's cameras: top-left origin, first pixel centre at 0.
            ud = (L[0] * x[0] + L[1] * x[1] + L[2] * x[2] + L[3]) / den + 0.5
            vd = (L[4] * x[0] + L[5] * x[1] + L[6] * x[2] + L[7]) / den + 0.5
            worst = max(worst, float(np.hypot(u - ud, v - vd)))
        assert worst < 0.05, f"{prim.GetName()}: {worst} px from the DLT"


def test_joint_status_reaches_the_usda(wingfit, tmp_path):
    """Carried and unfitted joints are told apart in the usda, which validates, and unfitted
    frames get no time samples."""
    fit = with_gaps(run_capture(wingfit, tmp_path, None))
    out = tmp_path / "gaps.usda"
    wingfit("export", fit, "--format", "usda", "--out", out)
    stage = Usd.Stage.Open(str(out))
    registry = UsdValidation.ValidationRegistry()
    errors = UsdValidation.ValidationContext(registry.GetOrLoadAllValidators()).Validate(stage)
    assert not errors, [(e.GetName(), e.GetMessage()) for e in errors]
    assert not twice_authored(fit / "wing.usda")
    rows = read_joints(fit / "joints.csv")
    data = check_joint_status(stage, rows)
    assert list(data["elbow"]["status"])[:3] == ["fitted", "carried", "fitted"]
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Wing/Skeleton/Motion"))
    assert [int(t) for t in anim.GetRotationsAttr().GetTimeSamples()] == posed_frames(rows)
