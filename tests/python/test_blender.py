"""Blender (bpy 5.0.1, headless) imports wing.glb and wing.usda as one armature whose bones follow
joints.csv."""

import csv
import json
import subprocess

import pytest

from conftest import ROOT
from test_gltf import run_capture

BLENDER_PY = ROOT / ".venv-blender" / "bin" / "python"


@pytest.mark.parametrize("seed", [None, 2])
@pytest.mark.parametrize("name", ["wing.glb", "wing.usda"])
def test_blender_imports_one_armature_that_follows_the_fit(wingfit, tmp_path, seed, name):
    if not BLENDER_PY.exists():
        pytest.fail(f"{BLENDER_PY} is missing: tests/run_all.sh makes it")
    fit = run_capture(wingfit, tmp_path, seed)
    with open(fit / "joints.csv") as f:
        rows = [[float(v) for v in r] for r in list(csv.reader(f))[1:]]
    fitted = [i for i, r in enumerate(rows) if r[2] == r[2]]
    frames = fitted[:: max(1, len(fitted) // 6)]
    p = subprocess.run(
        [str(BLENDER_PY), str(ROOT / "tests" / "python" / "blender_heads.py"), str(fit / name), "500", *map(str, frames)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    line = next(l for l in p.stdout.splitlines() if l.startswith("HEADS "))
    out = json.loads(line[len("HEADS ") :])
    assert len(out["armatures"]) == 1, out["armatures"]
    worst = 0.0
    for f in frames:
        heads = out["heads"][str(f)]
        for bone, col in [("humerus", 2), ("forearm", 5), ("manus", 8)]:
            worst = max(worst, max(abs(heads[bone][k] - rows[f][col + k]) for k in range(3)))
    assert worst < 1e-4, f"{name}: bone heads off by {worst} m"


def test_blender_cameras_project_like_the_dlt(wingfit, tmp_path):
    """Blender cameras made from `wingfit cameras` see the starling's calibration points where the
    DLT does (DLTdv 7 coefficients: bottom-left origin, first pixel centre at 1)."""
    import numpy as np

    from conftest import data_dir

    if not BLENDER_PY.exists():
        pytest.fail(f"{BLENDER_PY} is missing: tests/run_all.sh makes it")
    d = data_dir("starling-windtunnel")
    sizes = [1272, 1264, 1264, 1024]
    session = (
        f'fps = 250.0\nunits = "m"\nup = "+z"\nrig = "{ROOT / "rigs" / "red_winged_blackbird.toml"}"\n'
        f'[capture]\ndlt = "{d / "calib_02_dltCoefs.csv"}"\nxypts = "{d / "r07_xypts.csv"}"\n[markers]\npt1 = "wrist"\n'
    )
    for k, w in enumerate(sizes):
        session += f'[[camera]]\nname = "cam{k + 1}"\nimage_size = [{w}, 1024]\norigin = "bottom-left"\npixel_center = 1\n'
    (tmp_path / "s.toml").write_text(session)
    cams = json.loads(wingfit("cameras", tmp_path / "s.toml", "--json").stdout)
    coefs = np.array([[float(v) for v in r] for r in csv.reader(open(d / "calib_02_dltCoefs.csv"))])
    rows = list(csv.DictReader(open(d / "calib_02_easyWand_frame5_with_uv.csv")))
    pts = [[float(r[k]) for k in "XYZ"] for r in rows if r["X"] != "NaN"]
    (tmp_path / "pts.json").write_text(json.dumps(pts))
    for k, c in enumerate(cams):
        (tmp_path / "cam.json").write_text(json.dumps(c))
        p = subprocess.run(
            [str(BLENDER_PY), str(ROOT / "tests" / "python" / "blender_camera_project.py"), str(tmp_path / "cam.json"), str(tmp_path / "pts.json")],
            capture_output=True, text=True, timeout=300,
        )
        assert p.returncode == 0, p.stderr[-2000:]
        got = json.loads(next(l for l in p.stdout.splitlines() if l.startswith("PIXELS "))[7:])
        L, h = coefs[:, k], c["image_size"][1]
        worst = 0.0
        for x, (u, v) in zip(pts, got):
            den = L[8] * x[0] + L[9] * x[1] + L[10] * x[2] + 1
            ud = (L[0] * x[0] + L[1] * x[1] + L[2] * x[2] + L[3]) / den
            vd = (L[4] * x[0] + L[5] * x[1] + L[6] * x[2] + L[7]) / den
            worst = max(worst, float(np.hypot(u - (ud - 0.5), v - (h - (vd - 0.5)))))
        assert worst < 0.05, f"camera {k + 1}: Blender camera {worst} px from the DLT"
