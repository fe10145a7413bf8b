"""wingfit against Python peers written as a capable user would, on one large DLTdv set.

  make DIR                       write DIR/cal_dltCoefs.csv and DIR/trial_xypts.csv (4 cameras)
  reconstruct DLT XYPTS PREFIX   pandas + numpy DLT triangulation: PREFIXxyzpts.csv, PREFIXxyzres.csv
  fill XYPTS MAX_GAP SMOOTH PREFIX   csaps gap filling (wingfit fill's rule): PREFIXxypts.csv
  bench --wingfit BIN --dir DIR  the above timed against `wingfit reconstruct` and `wingfit fill`,
                                 best of --repeat, and the outputs compared

Run through bench/peer.sh, which builds wingfit and the Python environment first.
"""

import argparse
import math
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

IMAGE = (1280, 1024)


def look_at(centre, target, up=(0.0, 0.0, 1.0)):
    """World-to-camera rotation of a camera at `centre` looking at `target` (x right, y down, z forward)."""
    z = np.asarray(target, float) - centre
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.vstack([x, y, z])


def dlt_of(f_px, centre, target):
    """The 11 DLT coefficients of a pinhole camera (top-left origin, 0-based pixel centres)."""
    k = np.array([[f_px, 0, (IMAGE[0] - 1) / 2], [0, f_px, (IMAGE[1] - 1) / 2], [0, 0, 1.0]])
    r = look_at(np.asarray(centre, float), target)
    p = k @ np.hstack([r, -(r @ np.asarray(centre, float))[:, None]])
    p /= p[2, 3]
    return p.reshape(-1)[:11]


def make(out, n_points, n_frames, seed):
    """A 4-camera capture of `n_points` markers over `n_frames`: smooth wingbeat-like paths within
    about 0.3 m of the origin, projected with 0.5 px noise, and occlusion runs of 1-40 frames
    that leave about 8% of the samples missing."""
    import pandas as pd

    rng = np.random.default_rng(seed)
    out.mkdir(parents=True, exist_ok=True)
    cams = [
        dlt_of(1500, (2.0, 0.1, 0.3), (0, 0, 0)),
        dlt_of(1400, (-0.2, 2.1, 0.4), (0, 0, 0)),
        dlt_of(1600, (-1.9, -0.6, 0.5), (0, 0, 0)),
        dlt_of(1450, (0.3, -0.4, 2.2), (0, 0, 0)),
    ]
    dlt = np.column_stack(cams)
    pd.DataFrame(dlt).to_csv(out / "cal_dltCoefs.csv", header=False, index=False)
    t = np.arange(n_frames) / 500.0
    base = rng.uniform(-0.15, 0.15, (n_points, 3))
    amp = rng.uniform(0.02, 0.12, (n_points, 3))
    phase = rng.uniform(0, 2 * np.pi, (n_points, 3))
    freq = 13.0 + rng.uniform(-0.5, 0.5, (n_points, 1))
    drift = rng.uniform(-0.05, 0.05, (n_points, 3))
    # (frames, points, 3)
    xyz = base + drift * (t[:, None, None] / t[-1]) + amp * np.sin(
        2 * np.pi * freq * t[:, None, None] + phase
    )
    cols = np.empty((n_frames, n_points, 4, 2))
    for c, l in enumerate(cams):
        den = xyz @ l[8:11] + 1
        cols[:, :, c, 0] = (xyz @ l[0:3] + l[3]) / den
        cols[:, :, c, 1] = (xyz @ l[4:7] + l[7]) / den
    cols += rng.normal(0, 0.5, cols.shape)
    # Occlusions: per (point, camera), runs of 1-40 frames until ~8% are hidden.
    hidden = np.zeros((n_frames, n_points, 4), bool)
    for p in range(n_points):
        for c in range(4):
            target = rng.uniform(0.04, 0.12) * n_frames
            while hidden[:, p, c].sum() < target:
                length = int(rng.integers(1, 41))
                start = int(rng.integers(0, n_frames - length))
                hidden[start : start + length, p, c] = True
    cols[hidden] = np.nan
    header = [f"pt{p + 1}_cam{c + 1}_{a}" for p in range(n_points) for c in range(4) for a in "XY"]
    pd.DataFrame(cols.reshape(n_frames, -1), columns=header).to_csv(
        out / "trial_xypts.csv", index=False, na_rep="NaN"
    )
    return float(hidden.mean())


def point_names(columns, n_cams):
    return [columns[k].rsplit("_cam", 1)[0] for k in range(0, len(columns), 2 * n_cams)]


def reconstruct(dlt_path, xy_path, prefix):
    """DLTdv's reconstruction: per frame and point, the cameras with u and v present (at least 2),
    rows [u L9 - L1, u L10 - L2, u L11 - L3] X = L4 - u (and v with L5-L8), solved by least
    squares through the 3x3 normal equations, batched over every point-frame; residual
    sqrt(SSE / (2n - 3)) in pixels."""
    import pandas as pd

    L = pd.read_csv(dlt_path, header=None).to_numpy(float).T  # (cams, 11)
    df = pd.read_csv(xy_path)
    n_cams = L.shape[0]
    names = point_names(list(df.columns), n_cams)
    n_f, n_p = len(df), len(names)
    uv = df.to_numpy(float).reshape(n_f, n_p, n_cams, 2)
    u, v = uv[..., 0], uv[..., 1]
    seen = np.isfinite(u) & np.isfinite(v)
    w = seen.astype(float)[..., None]
    u0, v0 = np.where(seen, u, 0.0), np.where(seen, v, 0.0)
    # (f, p, c, 3) rows and (f, p, c) right-hand sides; unseen cameras weighted out.
    ru = (u0[..., None] * L[:, 8:11] - L[:, 0:3]) * w
    rv = (v0[..., None] * L[:, 8:11] - L[:, 4:7]) * w
    bu = (L[:, 3] - u0) * seen
    bv = (L[:, 7] - v0) * seen
    A = np.einsum("fpci,fpcj->fpij", ru, ru) + np.einsum("fpci,fpcj->fpij", rv, rv)
    b = np.einsum("fpci,fpc->fpi", ru, bu) + np.einsum("fpci,fpc->fpi", rv, bv)
    n = seen.sum(-1)
    ok = n >= 2
    xyz = np.full((n_f, n_p, 3), np.nan)
    xyz[ok] = np.linalg.solve(A[ok], b[ok][..., None])[..., 0]
    den = xyz @ L[:, 8:11].T + 1  # (f, p, c)
    pu = (xyz @ L[:, 0:3].T + L[:, 3]) / den
    pv = (xyz @ L[:, 4:7].T + L[:, 7]) / den
    sse = np.where(seen, (pu - u) ** 2 + (pv - v) ** 2, 0.0).sum(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        res = np.where(ok, np.sqrt(sse / (2 * n - 3)), np.nan)
    pd.DataFrame(
        xyz.reshape(n_f, -1), columns=[f"{p}_{a}" for p in names for a in "XYZ"]
    ).to_csv(f"{prefix}xyzpts.csv", index=False, na_rep="NaN")
    pd.DataFrame(res, columns=[f"{p}_dltres" for p in names]).to_csv(
        f"{prefix}xyzres.csv", index=False, na_rep="NaN"
    )


def fill(xy_path, max_gap, smooth, prefix):
    """wingfit fill's rule with csaps: each (point, camera) series fitted on its present samples
    (u and v together: one p, as csaps computes it from the sites), evaluated only in the
    interior gaps of at most `max_gap` frames; everything else is kept as it was."""
    import pandas as pd
    from csaps import csaps

    df = pd.read_csv(xy_path)
    values = df.to_numpy(float)
    out = values.copy()
    frames = np.arange(len(df), dtype=float)
    for k in range(0, values.shape[1], 2):
        present = np.isfinite(values[:, k]) & np.isfinite(values[:, k + 1])
        idx = np.flatnonzero(present)
        if len(idx) < 2:
            continue
        step = np.diff(idx)
        starts, lengths = idx[:-1][step > 1] + 1, step[step > 1] - 1
        keep = lengths <= max_gap
        if not keep.any():
            continue
        at = np.concatenate([np.arange(s, s + n) for s, n in zip(starts[keep], lengths[keep])])
        got = csaps(frames[idx], values[idx, k : k + 2].T, frames[at], smooth=smooth)
        out[at, k : k + 2] = (got.values if smooth is None else got).T
    pd.DataFrame(out, columns=df.columns).to_csv(f"{prefix}xypts.csv", index=False, na_rep="NaN")


def best_of(cmd, repeat):
    """The shortest wall time of `repeat` runs, and the CPU time (user + system) of that run."""
    times = []
    for _ in range(repeat):
        # Written data reaches the disk before a run starts: otherwise the kernel's write-back
        # of the data set, or of an earlier run's outputs, lands on whichever run is timed then.
        os.sync()
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        times.append((wall, cpu))
    return min(times)


def max_diff(a_path, b_path):
    """Largest |a - b| over two CSVs of the same shape, and whether their NaNs are the same cells."""
    a = np.genfromtxt(a_path, delimiter=",", skip_header=1)
    b = np.genfromtxt(b_path, delimiter=",", skip_header=1)
    if a.shape != b.shape:
        raise SystemExit(f"{a_path} is {a.shape} but {b_path} is {b.shape}")
    same_gaps = bool(np.array_equal(np.isnan(a), np.isnan(b)))
    d = np.abs(a - b)
    return float(np.nanmax(d)), same_gaps


def bench(args):
    d = Path(args.dir)
    smooth = None if args.smooth == "auto" else float(args.smooth)
    missing = make(d, args.points, args.frames, args.seed)
    size = (d / "trial_xypts.csv").stat().st_size
    print(
        f"data: {args.points} points x {args.frames} frames x 4 cameras "
        f"({args.points * args.frames:,} point-frames), {missing:.1%} of 2D samples missing, "
        f"xypts {size / 1e6:.0f} MB"
    )
    dlt, xy = d / "cal_dltCoefs.csv", d / "trial_xypts.csv"
    me = [sys.executable, __file__]
    wf = [args.wingfit, "--progress", "none"]
    smooth_args = [] if smooth is None else ["--smooth", str(smooth)]
    runs = {
        "reconstruct": (
            wf + ["reconstruct", "--dlt", dlt, "--xypts", xy, "--out", d / "wf_"],
            me + ["reconstruct", dlt, xy, d / "py_"],
        ),
        "fill": (
            wf + ["fill", "--xypts", xy, "--max-gap", str(args.max_gap), "--out", d / "wffill_"]
            + smooth_args,
            me + ["fill", xy, str(args.max_gap), args.smooth, d / "pyfill_"],
        ),
    }
    peer_name = {"reconstruct": "pandas+numpy", "fill": "pandas+csaps"}
    ratios = {}
    # The machine's load before the runs: on a shared machine, other work takes cores from
    # wingfit's threads more than from the single-threaded peers, and the CPU times show it.
    print(f"load average before the runs: {os.getloadavg()[0]:.2f} ({args.cores} cores)")
    for task, (wcmd, pcmd) in runs.items():
        tw, cw = best_of(wcmd, args.repeat)
        tp, cp = best_of(pcmd, args.repeat)
        ratios[task] = tp / tw
        print(
            f"{task:12s} wingfit {tw:7.3f} s   {peer_name[task]} {tp:7.3f} s   "
            f"wingfit is {tp / tw:5.1f}x faster (best of {args.repeat}, {args.cores} cores); "
            f"CPU time {cw:.3f} s against {cp:.3f} s"
        )
    worst = {}
    for label, a, b in [
        ("xyz (m)", "wf_xyzpts.csv", "py_xyzpts.csv"),
        ("residual (px)", "wf_xyzres.csv", "py_xyzres.csv"),
        ("filled u, v (px)", "wffill_xypts.csv", "pyfill_xypts.csv"),
    ]:
        diff, same = max_diff(d / a, d / b)
        worst[label] = diff
        print(f"agreement: {label:17s} max |wingfit - peer| = {diff:.2e}, same gaps: {same}")
        if not same:
            raise SystemExit(f"{a} and {b} differ in which cells are missing")
    bad = [k for k, v in worst.items() if not v <= args.tolerance]
    if bad:
        raise SystemExit(f"disagreement above {args.tolerance:g}: {', '.join(bad)}")
    print(f"all outputs agree within {args.tolerance:g}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    m = sub.add_parser("make")
    m.add_argument("dir")
    m.add_argument("--points", type=int, default=250)
    m.add_argument("--frames", type=int, default=4000)
    m.add_argument("--seed", type=int, default=14)
    r = sub.add_parser("reconstruct")
    r.add_argument("dlt")
    r.add_argument("xypts")
    r.add_argument("prefix")
    f = sub.add_parser("fill")
    f.add_argument("xypts")
    f.add_argument("max_gap", type=int)
    f.add_argument("smooth", help="csaps' p, or `auto`")
    f.add_argument("prefix")
    b = sub.add_parser("bench")
    b.add_argument("--wingfit", required=True)
    b.add_argument("--dir", required=True)
    b.add_argument("--points", type=int, default=250)
    b.add_argument("--frames", type=int, default=4000)
    b.add_argument("--seed", type=int, default=14)
    b.add_argument("--max-gap", type=int, default=20)
    b.add_argument("--smooth", default="0.5", help="csaps' p, or `auto`")
    b.add_argument("--repeat", type=int, default=3)
    b.add_argument("--tolerance", type=float, default=1e-9)
    b.add_argument("--cores", default="?")
    a = ap.parse_args()
    if a.cmd == "make":
        print(f"{make(Path(a.dir), a.points, a.frames, a.seed):.3f} of samples missing")
    elif a.cmd == "reconstruct":
        reconstruct(a.dlt, a.xypts, a.prefix)
    elif a.cmd == "fill":
        fill(a.xypts, a.max_gap, None if a.smooth == "auto" else float(a.smooth), a.prefix)
    else:
        bench(a)


if __name__ == "__main__":
    main()
