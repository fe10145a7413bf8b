"""The synthetic footage and `wingfit overlay`: marker dots where wingfit projects the true
markers, and the overlay's wing mask over the footage's wing silhouette."""

import csv
import math

import numpy as np
import pytest
from PIL import Image

from conftest import ROOT

RIG = ROOT / "rigs" / "red_winged_blackbird.toml"
SAMPLE = ROOT / "examples" / "sample"
# The grey levels `wingfit synth` draws with (exporters/src/footage.rs).
BACKGROUND, WING = 16, 90


def xypts(path):
    """{(point, camera): [(u, v) or None per frame]} from a DLTdv xypts file."""
    with open(path) as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    out = {}
    for k in range(0, len(header), 2):
        point, cam = header[k].rsplit("_cam", 1)
        cam = int(cam.split("_")[0])
        out[(point, cam)] = [None if r[k] in ("", "NaN") else (float(r[k]), float(r[k + 1])) for r in body]
    return out


def frame(path):
    return np.asarray(Image.open(path), dtype=np.float64)


def test_footage_dots_sit_where_wingfit_projects_the_true_markers(wingfit, tmp_path):
    # Without noise, synth's 2D tracks are wingfit's projection of the true markers; the footage
    # does not depend on the noise (the sample's is checked to be the same frames).
    wingfit("synth", "--rig", RIG, "--seed", 1, "--noise", 0, "--out", tmp_path)
    assert (tmp_path / "footage" / "side" / "00042.png").read_bytes() == (SAMPLE / "footage" / "side" / "00042.png").read_bytes()
    tracks = xypts(tmp_path / "trial_xypts.csv")
    names = {1: "side", 2: "rear"}
    errors, visible = [], 0
    for cam, name in names.items():
        for f in range(1, 99, 3):
            img = frame(tmp_path / "footage" / name / f"{f:05d}.png")
            here = {p: t[f] for (p, c), t in tracks.items() if c == cam and t[f] is not None}
            visible += len(here)
            for p, (u, v) in here.items():
                r = int(math.ceil(dot_radius(tracks[(p, cam)], f) + 1))
                if any(math.hypot(u - a, v - b) < r + dot_radius(tracks[(q, cam)], f) for q, (a, b) in here.items() if q != p):
                    continue  # another dot too close to tell apart
                # Pixel (i, j)'s centre is at (i, j): the session's top-left, centre-0 convention.
                i0, j0 = int(round(u)), int(round(v))
                win = img[j0 - r : j0 + r + 1, i0 - r : i0 + r + 1]
                ring = np.concatenate([win[0], win[-1], win[:, 0], win[:, -1]])
                if ring.max() - ring.min() > 2:
                    continue  # on the wing's edge: no single background to take away
                w = np.clip(win - np.median(ring), 0, None)
                if w.sum() < 100:
                    continue
                jj, ii = np.mgrid[j0 - r : j0 + r + 1, i0 - r : i0 + r + 1]
                cu, cv = (w * ii).sum() / w.sum(), (w * jj).sum() / w.sum()
                errors.append(math.hypot(cu - u, cv - v))
    # Most dots touch another dot or the wing's edge at this scale; the rest are measured.
    assert len(errors) >= 40, f"only {len(errors)} of {visible} dots could be measured"
    errors.sort()
    print(f"dot centroids: {len(errors)} dots, median {errors[len(errors) // 2]:.3f} px, worst {errors[-1]:.3f} px")
    assert errors[-1] < 0.5, f"a dot's centroid is {errors[-1]:.3f} px from the projection"


def dot_radius(track, f):
    """How far a marker's dot reaches from its projection: the drawn radius (2.5 px and its
    antialiased edge) and half a frame's motion either way, over which the shutter smears it."""
    before, after = track[max(f - 1, 0)], track[min(f + 1, len(track) - 1)]
    half = 0.0 if before is None or after is None else 0.25 * math.hypot(after[0] - before[0], after[1] - before[1])
    return 3.5 + half


@pytest.mark.parametrize("camera", ["side", "rear"])
def test_overlay_wing_mask_covers_the_footage_silhouette(wingfit, tmp_path, camera):
    """Compared as antialiased coverage (a soft IoU), because the wing is small in the study's
    cameras (about 60 px across) and edge-on in some frames, where a thresholded mask would be
    mostly edge. Pixels under marker dots are left out: a dot off the wing is not wing."""
    wingfit("run", SAMPLE / "session.toml", "--out", tmp_path / "fit")
    wingfit("overlay", SAMPLE / "session.toml", "--fit", tmp_path / "fit", "--camera", camera, "--out", tmp_path / "ov", "--mask", "--no-footage")
    tracks = xypts(SAMPLE / "trial_xypts.csv")
    cam = {"side": 1, "rear": 2}[camera]
    total_i = total_u = 0.0
    per_frame = []
    for f in range(100):
        img = frame(SAMPLE / "footage" / camera / f"{f:05d}.png")
        footage = np.clip((img - BACKGROUND) / (WING - BACKGROUND), 0, 1)
        mask = frame(tmp_path / "ov" / f"{camera}_mask_{f:05d}.png") / 255
        # Only the part of the image that either one touches counts (and is worth computing).
        js, is_ = np.nonzero((footage > 0) | (mask > 0))
        box = np.s_[js.min() : js.max() + 1, is_.min() : is_.max() + 1]
        footage, mask = footage[box], mask[box]
        keep = np.ones(footage.shape, bool)
        jj, ii = np.mgrid[box]
        for (p, c), t in tracks.items():
            if c == cam and t[f] is not None:
                u, v = t[f]
                keep &= (ii - u) ** 2 + (jj - v) ** 2 > dot_radius(t, f) ** 2
        inter = np.minimum(footage, mask)[keep].sum()
        union = np.maximum(footage, mask)[keep].sum()
        total_i, total_u = total_i + inter, total_u + union
        if footage[keep].sum() >= 200:
            per_frame.append((inter / union, f))
    pooled = total_i / total_u
    worst = min(per_frame)
    at_least = sum(iou >= 0.9 for iou, _ in per_frame)
    print(f"{camera}: wing mask IoU {pooled:.3f} over all frames; {at_least} of the {len(per_frame)} frames that show 200 px or more of wing reach 0.9, worst {worst[0]:.3f} (frame {worst[1]})")
    assert pooled >= 0.9
    # A frame's own IoU is only as steady as its wing is large: where the wing turns edge-on, a
    # few hundred pixels of it, a degree of the wing's plane is a large part of its area. Most
    # frames must still reach 0.9 on their own.
    assert len(per_frame) >= 20 and at_least >= 0.85 * len(per_frame), (at_least, len(per_frame), worst)
