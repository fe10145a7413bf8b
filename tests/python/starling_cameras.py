"""The starling's cameras for the camera tests: a session with their [[camera]] tables, the DLT
coefficients, the easyWand calibration points, and where the DLT puts a point in pixels from the
image's top-left corner (the coordinates Blender and USD cameras use)."""

import csv

import numpy as np

from conftest import ROOT, data_dir

# Image sizes from easyWand's summary.
SIZES = [1272, 1264, 1264, 1024]


def write_session(tmp_path):
    d = data_dir("starling-windtunnel")
    text = (
        f'fps = 250.0\nunits = "m"\nup = "+z"\nrig = "{ROOT / "rigs" / "red_winged_blackbird.toml"}"\n'
        f'[capture]\ndlt = "{d / "calib_02_dltCoefs.csv"}"\nxypts = "{d / "r07_xypts.csv"}"\n[markers]\npt1 = "wrist"\n'
    )
    # DLTdv 7 digitised with a bottom-left origin and the first pixel centre at 1.
    for k, w in enumerate(SIZES):
        text += f'[[camera]]\nname = "cam{k + 1}"\nimage_size = [{w}, 1024]\norigin = "bottom-left"\npixel_center = 1\n'
    path = tmp_path / "starling_session.toml"
    path.write_text(text)
    return path


def coefficients_and_points():
    d = data_dir("starling-windtunnel")
    coefs = np.array([[float(v) for v in r] for r in csv.reader(open(d / "calib_02_dltCoefs.csv"))])
    rows = list(csv.DictReader(open(d / "calib_02_easyWand_frame5_with_uv.csv")))
    pts = np.array([[float(r[k]) for k in "XYZ"] for r in rows if r["X"] != "NaN"])
    return coefs, pts


def dlt_corner_pixels(L, x, height):
    den = L[8] * x[0] + L[9] * x[1] + L[10] * x[2] + 1
    u = (L[0] * x[0] + L[1] * x[1] + L[2] * x[2] + L[3]) / den
    v = (L[4] * x[0] + L[5] * x[1] + L[6] * x[2] + L[7]) / den
    return u - 0.5, height - (v - 0.5)
