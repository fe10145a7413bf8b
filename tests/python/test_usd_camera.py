"""`wingfit cameras` USD attributes, checked by Pixar's own camera model: a UsdGeomCamera built from
them projects the starling's calibration points where the DLT does."""

import json

import numpy as np
from pxr import Gf, Usd, UsdGeom

from starling_cameras import coefficients_and_points, dlt_corner_pixels, write_session



def test_usd_cameras_project_like_the_dlt(wingfit, tmp_path):
    cams = json.loads(wingfit("cameras", write_session(tmp_path), "--json").stdout)
    coefs, pts = coefficients_and_points()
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
        worst = 0.0
        for x in pts:
            q = proj.Transform(view.Transform(Gf.Vec3d(*x)))  # normalised device coordinates
            u, v = (q[0] + 1) / 2 * w, (1 - q[1]) / 2 * h
            uc, vc = dlt_corner_pixels(coefs[:, k], x, h)
            worst = max(worst, float(np.hypot(u - uc, v - vc)))
        assert worst < 0.05, f"camera {k + 1}: USD camera {worst} px from the DLT"
