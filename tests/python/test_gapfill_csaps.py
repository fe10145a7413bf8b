"""wingfit's gap filling against the Python csaps package (a port of MATLAB's csaps)."""

import csv
import math

import numpy as np
import pytest
from csaps import csaps

from conftest import data_dir


def read_xypts(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    header = rows[0]
    values = np.array([[float(c) for c in r] for r in rows[1:]])
    return header, values


def read_provenance(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def write_xypts(path, header, values):
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in values:
            f.write(",".join("NaN" if math.isnan(v) else repr(float(v)) for v in r) + "\n")


def gaps(present):
    """(start, length) of the interior runs of missing samples."""
    idx = np.flatnonzero(present)
    out = []
    for a, b in zip(idx[:-1], idx[1:]):
        if b - a > 1:
            out.append((a + 1, b - a - 1))
    return out


def check_against_csaps(wingfit, tmp_path, header, values, max_gap, smooth):
    src = tmp_path / "in_xypts.csv"
    write_xypts(src, header, values)
    args = ["fill", "--xypts", src, "--max-gap", max_gap, "--out", tmp_path / "out_"]
    if smooth is not None:
        args += ["--smooth", smooth]
    wingfit(*args)
    h2, filled = read_xypts(tmp_path / "out_xypts.csv")
    ph, prov = read_provenance(tmp_path / "out_xyprovenance.csv")
    assert filled.shape == values.shape
    frames = np.arange(values.shape[0], dtype=float)
    worst, n_filled = 0.0, 0
    for k in range(0, values.shape[1], 2):
        present = np.isfinite(values[:, k]) & np.isfinite(values[:, k + 1])
        if present.sum() < 2:
            continue
        x = frames[present]
        # Provenance column of this point and camera: `<name>_cam<c>`.
        pcol = ph.index(header[k].rsplit("_", 1)[0])
        for start, length in gaps(present):
            fr = np.arange(start, start + length)
            should_fill = length <= max_gap
            for f in fr:
                assert prov[f][pcol] == ("filled" if should_fill else "missing")
            if not should_fill:
                assert np.all(np.isnan(filled[fr, k]))
                continue
            for j in (k, k + 1):
                want = csaps(x, values[present, j], frames[fr], smooth=smooth)
                if smooth is None:
                    # csaps returns the automatic smoothing parameter with the values.
                    want = want.values
                worst = max(worst, float(np.max(np.abs(filled[fr, j] - want))))
            n_filled += length
        # Measured samples are untouched, and nothing outside the measured range is made up.
        assert np.array_equal(filled[present, k], values[present, k])
        first, last = np.flatnonzero(present)[[0, -1]]
        assert np.all(np.isnan(filled[:first, k])) and np.all(np.isnan(filled[last + 1 :, k]))
    assert n_filled > 0
    assert worst <= 1e-6, f"worst difference from csaps {worst:.3e} px"
    return worst, n_filled


@pytest.mark.parametrize("smooth", [None, 0.05, 0.5, 0.9, 1.0])
def test_synthetic_tracks_match_csaps(wingfit, tmp_path, smooth):
    rng = np.random.default_rng(4)
    n = 300
    header = [f"pt{p}_cam{c}_{a}" for p in (1, 2, 3) for c in (1, 2) for a in "XY"]
    t = np.arange(n)
    values = np.column_stack(
        [400 + 150 * np.sin(0.05 * t * (1 + 0.1 * j) + j) + rng.normal(0, 1.5, n) for j in range(len(header))]
    )
    for c in range(0, len(header), 2):
        for _ in range(6):
            s, l = rng.integers(1, n - 40), rng.integers(1, 25)
            values[s : s + l, c : c + 2] = np.nan
    check_against_csaps(wingfit, tmp_path, header, values, max_gap=15, smooth=smooth)


@pytest.mark.parametrize("smooth", [None, 0.3])
def test_real_starling_gaps_match_csaps(wingfit, tmp_path, smooth):
    d = data_dir("starling-windtunnel")
    header, values = read_xypts(d / "r07_xypts.csv")
    check_against_csaps(wingfit, tmp_path, header, values, max_gap=30, smooth=smooth)


def test_replace_measured_gives_the_smoothed_values(wingfit, tmp_path):
    rng = np.random.default_rng(9)
    t = np.arange(120, dtype=float)
    values = np.column_stack([300 + 40 * np.cos(0.1 * t) + rng.normal(0, 2, 120), 200 + rng.normal(0, 2, 120)])
    values[50:55] = np.nan
    src = tmp_path / "in_xypts.csv"
    write_xypts(src, ["pt1_cam1_X", "pt1_cam1_Y"], values)
    wingfit("fill", "--xypts", src, "--max-gap", 10, "--smooth", 0.2, "--replace-measured", "--out", tmp_path / "s_")
    _, out = read_xypts(tmp_path / "s_xypts.csv")
    _, prov = read_provenance(tmp_path / "s_xyprovenance.csv")
    present = np.isfinite(values[:, 0])
    want = csaps(t[present], values[present, 0], t, smooth=0.2)
    assert np.max(np.abs(out[:, 0] - want)) <= 1e-6
    assert {prov[f][0] for f in np.flatnonzero(present)} == {"smoothed"}
    assert {prov[f][0] for f in range(50, 55)} == {"filled"}
