"""`wingfit cameras` USD attributes, checked by Pixar's own camera model: a UsdGeomCamera built from
them projects the starling's calibration points where the DLT does."""

import csv
import json

import numpy as np
from pxr import Gf, Usd, UsdGeom

from conftest import ROOT, data_dir

SIZES = [1272, 1264, 1264, 1024]


def test_usd_cameras_project_like_the_dlt(wingfit, tmp_path):
    d = data_dir("starling-windtunnel")
    session = (
        f'fps = 250.0\nunits = "m"\nup = "+z"\nrig = "{ROOT / "rigs" / "red_winged_blackbird.toml"}"\n'
        f'[capture]\ndlt = "{d / "calib_02_dltCoefs.csv"}"\nxypts = "{d / "r07_xypts.csv"}"\n[markers]\npt1 = "wrist"\n'
    )
    for k, w in enumerate(SIZES):
        session += f'[[camera]]\nname = "cam{k + 1}"\nimage_size = [{w}, 1024]\norigin = "bottom-left"\npixel_center = 1\n'
    (tmp_path / "s.toml").write_text(session)
    cams = json.loads(wingfit("cameras", tmp_path / "s.toml", "--json").stdout)

    coefs = np.array([[float(v) for v in r] for r in csv.reader(open(d / "calib_02_dltCoefs.csv"))])
    rows = list(csv.DictReader(open(d / "calib_02_easyWand_frame5_with_uv.csv")))
    pts = np.array([[float(r[k]) for k in "XYZ"] for r in rows if r["X"] != "NaN"])

    stage = Usd.Stage.CreateInMemory()
    for k, c in enumerate(cams):
        w, h = c["image_size"]
        cam = UsdGeom.Camera.Define(stage, f"/cam{k + 1}")
        for name, value in c["usd"].items():
            cam.GetPrim().GetAttribute(name).Set(value)
        rot = np.array(c["blender"]["rotation"])  # columns: the camera's axes in the world
        m = np.eye(4)
        m[:3, :3] = rot.T  # USD rows are the axes
        m[3, :3] = c["blender"]["location"]
        UsdGeom.Xformable(cam).AddTransformOp().Set(Gf.Matrix4d(m.tolist()))
        frustum = cam.GetCamera(Usd.TimeCode.Default()).frustum
        view, proj = frustum.ComputeViewMatrix(), frustum.ComputeProjectionMatrix()
        L = coefs[:, k]
        worst = 0.0
        for x in pts:
            q = proj.Transform(view.Transform(Gf.Vec3d(*x)))  # normalised device coordinates
            u, v = (q[0] + 1) / 2 * w, (1 - q[1]) / 2 * h
            den = L[8] * x[0] + L[9] * x[1] + L[10] * x[2] + 1
            ud = (L[0] * x[0] + L[1] * x[1] + L[2] * x[2] + L[3]) / den
            vd = (L[4] * x[0] + L[5] * x[1] + L[6] * x[2] + L[7]) / den
            # DLTdv 7: bottom-left origin, first pixel centre at 1 -> top-left corner origin.
            uc, vc = ud - 0.5, h - (vd - 0.5)
            worst = max(worst, float(np.hypot(u - uc, v - vc)))
        assert worst < 0.05, f"camera {k + 1}: USD camera {worst} px from the DLT"
