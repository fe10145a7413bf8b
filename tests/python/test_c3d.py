"""C3D through wingfit against the Python references: every sample file in ../shared/data/c3d
that wingfit reads gives the points the `c3d` package (and ezc3d, where it reads the file) gives,
to float precision, missing samples included; the two damaged samples are refused; and a C3D
written by `wingfit convert` reads back in both with the same points and wingfit's provenance
note. (ezc3d swaps the residual word's two bytes, so residuals are compared with `c3d` only.)"""

import csv
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

from conftest import ROOT, data_dir

DAMAGED = {"Empty.c3d": "the file is empty", "bad_parameter_section.c3d": "the parameter section is corrupt"}


def ours(wingfit, path, tmp_path):
    """wingfit's reading: xyzpts in the file's own unit, [frame][point] = (x, y, z) or None."""
    out = tmp_path / (path.stem + ".csv")
    wingfit("convert", path, "--out", out)
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    labels = [h[:-2] for h in rows[0][::3]]
    points = []
    for r in rows[1:]:
        v = [float(x) for x in r]
        points.append([None if math.isnan(v[3 * i]) else v[3 * i : 3 * i + 3] for i in range(len(labels))])
    return labels, points


def package_c3d(path):
    import c3d

    with open(path, "rb") as h, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = c3d.Reader(h)
        points = [[None if row[3] < 0 else [float(v) for v in row[:3]] for row in pts] for _, pts, _ in r.read_frames()]
        labels, k = list(r.point_labels), 2
        # The package reads POINT:LABELS only.
        while r.get(f"POINT:LABELS{k}") is not None:
            labels += list(r.get(f"POINT:LABELS{k}").string_array)
            k += 1
        return [s.rstrip() for s in labels][: r.point_used], points


def package_ezc3d(path):
    """ezc3d in a child process: it crashes on some damaged files, and refuses MIPS files."""
    code = (
        "import ezc3d, json, sys, numpy as np\n"
        "c = ezc3d.c3d(sys.argv[1])\n"
        "p = c['data']['points']; r = c['data']['meta_points']['residuals'][0]\n"
        "print(json.dumps([[None if r[i, f] < 0 else [float(v) for v in p[:3, i, f]] for i in range(p.shape[1])] for f in range(p.shape[2])]))\n"
    )
    run = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True)
    if run.returncode != 0:
        return None
    import json

    return json.loads(run.stdout)


def differences(a, b):
    """Samples missing in one reading only, and points off by more than float32 precision."""
    assert len(a) == len(b), (len(a), len(b))
    missing, off, worst = 0, 0, 0.0
    for fa, fb in zip(a, b):
        for pa, pb in zip(fa, fb):
            if (pa is None) != (pb is None):
                missing += 1
            elif pa is not None:
                d = max(abs(x - y) for x, y in zip(pa, pb))
                worst = max(worst, d)
                off += d > 2e-4 + 1e-6 * max(abs(y) for y in pb)
    return missing, off, worst


def c3d_files():
    d = data_dir("c3d")
    return sorted(p for p in d.iterdir() if p.suffix.lower() == ".c3d")


def test_every_sample_file_reads_as_the_references_read_it(wingfit, tmp_path):
    compared = 0
    for path in c3d_files():
        if path.name in DAMAGED:
            r = wingfit("info", path, check=False)
            assert r.returncode == 1 and DAMAGED[path.name] in r.stderr, r.stderr
            continue
        labels, points = ours(wingfit, path, tmp_path)
        ref_labels, ref = package_c3d(path)
        named = [(a, b) for a, b in zip(labels, ref_labels) if b]
        assert all(a == b for a, b in named), (path.name, named[:3])
        missing, off, worst = differences(points, ref)
        line = f"{path.name}: {len(points)} frames x {len(labels)} points; vs c3d: {missing} missing apart, max |d| {worst:.2g}"
        assert missing == 0 and off == 0, line
        ez = package_ezc3d(path)
        if ez is not None and len(ez) == len(points) and labels:
            m2, o2, w2 = differences(points, ez)
            line += f"; vs ezc3d: {m2} missing apart, max |d| {w2:.2g}"
            # ezc3d misreads BKINtechnologies.c3d (every coordinate 1.0) when it reads it at all.
            if path.name != "BKINtechnologies.c3d":
                assert m2 == 0 and o2 == 0, line
        else:
            line += "; ezc3d does not read it"
        print(line)
        compared += 1
    assert compared >= 8, compared


def test_a_c3d_written_by_wingfit_reads_back_in_both_references(wingfit, tmp_path):
    s = ROOT / "examples" / "sample"
    wingfit("reconstruct", "--dlt", s / "cal_dltCoefs.csv", "--xypts", s / "trial_xypts.csv", "--out", f"{tmp_path}/s_", "--fill-gaps", "30")
    out = tmp_path / "s.c3d"
    wingfit("convert", tmp_path / "s_xyzpts.csv", "--out", out, "--units", "mm", "--fps", 500)
    labels, points = ours(wingfit, out, tmp_path)
    # The metres of the xyzpts, in millimetres.
    with open(tmp_path / "s_xyzpts.csv", newline="") as f:
        rows = list(csv.reader(f))
    metres = [[None if math.isnan(float(r[3 * i])) else [1000 * float(v) for v in r[3 * i : 3 * i + 3]] for i in range(len(labels))] for r in rows[1:]]
    for name, ref in (("ours", points), ("c3d", package_c3d(out)[1]), ("ezc3d", package_ezc3d(out))):
        assert ref is not None, f"{name} did not read wingfit's C3D"
        missing, off, worst = differences(ref, metres)
        print(f"wingfit's C3D read by {name}: {missing} missing apart, max |d| {worst:.2g} mm")
        assert missing == 0 and off == 0
    assert package_c3d(out)[0] == [h[:-2] for h in rows[0][::3]]
    import c3d

    with open(out, "rb") as h:
        note = c3d.Reader(h).get("WINGFIT:PROVENANCE").string_value
    assert "residual 0: filled" in note, note
