"""The BVH export, played back by forward kinematics, against joints.csv."""

import csv

import numpy as np

from conftest import BONE_HEADS, ROOT, read_joints


def rot(axis, deg):
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return {
        "X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def parse_bvh(path):
    """(joints, frames): each joint's name, parent index, rest offset, channels and, where it has
    one, its End Site's offset; and the MOTION rows."""
    lines = [l.strip() for l in open(path)]
    joints, stack, i = [], [], 0
    while lines[i] != "MOTION":
        w = lines[i].split()
        if w[0] in ("ROOT", "JOINT"):
            parent = next((k for k in reversed(stack) if k is not None), None)
            joints.append({"name": w[1], "parent": parent})
        elif w[0] == "{":
            # A brace opens the joint just named, or an end site (which has no joint).
            stack.append(len(joints) - 1 if lines[i - 1].split()[0] in ("ROOT", "JOINT") else None)
        elif w[0] == "}":
            stack.pop()
        elif w[0] == "OFFSET" and stack[-1] is not None:
            joints[stack[-1]]["offset"] = np.array([float(v) for v in w[1:]])
        elif w[0] == "OFFSET":
            owner = next(k for k in reversed(stack) if k is not None)
            joints[owner]["end"] = np.array([float(v) for v in w[1:]])
        elif w[0] == "CHANNELS":
            joints[stack[-1]]["channels"] = w[2:]
        i += 1
    frames = [[float(v) for v in l.split()] for l in lines[i + 3 :] if l]
    return joints, frames


def pose(joints, row):
    """Each joint's global (rotation, position). A position channel holds the joint's whole offset
    from its parent (it replaces OFFSET), as Blender's BVH importer reads it."""
    out, k = [], 0
    for j in joints:
        pos, r, moved = np.zeros(3), np.eye(3), False
        for ch in j["channels"]:
            v = row[k]
            k += 1
            if ch.endswith("position"):
                pos["XYZ".index(ch[0])] = v
                moved = True
            else:
                r = r @ rot(ch[0], v)
        local = pos if moved else j["offset"]
        if j["parent"] is None:
            out.append((r, local))
        else:
            p_r, p_t = out[j["parent"]]
            out.append((p_r @ r, p_t + p_r @ local))
    return out


def y_up(p):
    x, y, z = p
    return np.array([x, z, -y])


def test_bvh_plays_back_the_fitted_joints_and_feathers(wingfit, tmp_path):
    """The same skeleton as the glb's: the body, the arm and all 18 feathers, named with the
    wing's side; played back, the arm's heads are joints.csv's and each feather's End Site is its
    fitted tip in feathers.csv."""
    fit = tmp_path / "fit"
    wingfit("run", ROOT / "examples" / "sample" / "session.toml", "--out", fit)
    wingfit("export", fit, "--format", "bvh", "--out", tmp_path / "wing.bvh")
    joints, frames = parse_bvh(tmp_path / "wing.bvh")
    names = [j["name"] for j in joints]
    feathers = [f"p{k}" for k in range(1, 10)] + [f"s{k}" for k in range(1, 10)]
    assert names[:4] == ["body", "humerus.R", "forearm.R", "manus.R"], names
    assert sorted(names[4:]) == sorted(f"{f}.R" for f in feathers), names
    assert all(j["parent"] == 0 for j in joints[1:2]) and joints[2]["parent"] == 1 and joints[3]["parent"] == 2
    assert all("end" in joints[names.index(f"{f}.R")] for f in feathers)
    rows = read_joints(fit / "joints.csv")
    with open(fit / "feathers.csv") as f:
        header, *tips = list(csv.reader(f))
    assert len(frames) == len(rows) == len(tips)
    worst, worst_tip, checked = 0.0, 0.0, 0
    for k in range(0, len(rows), 9):
        g = pose(joints, frames[k])
        for j, (_, joint) in enumerate(BONE_HEADS, start=1):
            worst = max(worst, float(np.max(np.abs(g[j][1] - y_up(rows[k][joint])))))
        if tips[k][2] == "nan":
            continue
        checked += 1
        for f in feathers:
            c = header.index(f"{f}_tip_x")
            tip = y_up([float(v) for v in tips[k][c : c + 3]])
            j = names.index(f"{f}.R")
            r, t = g[j]
            worst_tip = max(worst_tip, float(np.max(np.abs(t + r @ joints[j]["end"] - tip))))
    print(f"BVH: arm heads within {worst:.1e} m of joints.csv, feather tips within {worst_tip:.1e} m of feathers.csv over {checked} frames")
    # BVH is written with 6 decimals.
    assert worst < 1e-5, worst
    assert checked >= 8 and worst_tip < 1e-5, (checked, worst_tip)
