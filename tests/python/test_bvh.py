"""The BVH export, played back by forward kinematics, against joints.csv."""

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
        elif w[0] == "CHANNELS":
            joints[stack[-1]]["channels"] = w[2:]
        i += 1
    frames = [[float(v) for v in l.split()] for l in lines[i + 3 :] if l]
    return joints, frames


def positions(joints, row):
    out, k = [], 0
    for j in joints:
        pos, r = np.zeros(3), np.eye(3)
        for ch in j["channels"]:
            v = row[k]
            k += 1
            if ch.endswith("position"):
                pos["XYZ".index(ch[0])] = v
            else:
                r = r @ rot(ch[0], v)
        if j["parent"] is None:
            g_r, g_t = r, j["offset"] + pos
        else:
            p_r, p_t = out[j["parent"]]
            g_r, g_t = p_r @ r, p_t + p_r @ j["offset"]
        out.append((g_r, g_t))
    return [t for _, t in out]


def test_bvh_plays_back_the_fitted_joints(wingfit, tmp_path):
    fit = tmp_path / "fit"
    wingfit("run", ROOT / "examples" / "sample" / "session.toml", "--out", fit)
    wingfit("export", fit, "--format", "bvh", "--out", tmp_path / "wing.bvh")
    joints, frames = parse_bvh(tmp_path / "wing.bvh")
    assert [j["name"] for j in joints] == ["root", "humerus", "forearm", "manus"]
    rows = read_joints(fit / "joints.csv")
    assert len(frames) == len(rows)
    worst = 0.0
    for k in range(0, len(rows), 9):
        p = positions(joints, frames[k])
        for j, (_, joint) in enumerate(BONE_HEADS, start=1):
            x, y, z = rows[k][joint]
            worst = max(worst, float(np.max(np.abs(p[j] - np.array([x, z, -y])))))
    # BVH is written with 6 decimals.
    assert worst < 1e-5, worst
