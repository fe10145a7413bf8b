"""wing.usda opened with Pixar's usd-core: metadata, validation, and UsdSkel's joint world
transforms against joints.csv."""

import csv

import pytest
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation

from test_gltf import run_capture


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

    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(stage.GetPrimAtPath("/Wing")), Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Wing/Skeleton")))
    names = [str(j).split("/")[-1] for j in query.GetJointOrder()]
    with open(fit / "joints.csv") as f:
        rows = [[float(v) for v in r] for r in list(csv.reader(f))[1:]]
    fitted = [i for i, r in enumerate(rows) if r[2] == r[2]]
    worst = 0.0
    for frame in fitted[:: max(1, len(fitted) // 7)]:
        xf = query.ComputeJointWorldTransforms(UsdGeom.XformCache(Usd.TimeCode(frame)))
        for name, col in [("humerus", 2), ("forearm", 5), ("manus", 8)]:
            t = xf[names.index(name)].ExtractTranslation()
            worst = max(worst, max(abs(t[k] - rows[frame][col + k]) for k in range(3)))
    assert worst < 1e-5, f"joint world positions off by {worst} m"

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
