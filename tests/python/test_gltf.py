"""wing.glb against the Khronos glTF validator, and its animated joints against joints.csv."""

import csv
import json
import pathlib
import struct
import subprocess

import numpy as np
import pytest

from conftest import BONE_HEADS, JOINTS, ROOT, exported, posed_frames, read_joints, reseal

NODE_TOOLS = ROOT / "tests" / "node"
RIG = ROOT / "rigs" / "red_winged_blackbird.toml"


def validate(glb):
    p = subprocess.run(["node", str(NODE_TOOLS / "validate_gltf.mjs"), str(glb)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def read_glb(path):
    data = pathlib.Path(path).read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2 and length == len(data)
    jlen, _ = struct.unpack_from("<II", data, 12)
    doc = json.loads(data[20 : 20 + jlen])
    blen, _ = struct.unpack_from("<II", data, 20 + jlen)
    binary = data[28 + jlen : 28 + jlen + blen]
    return doc, binary


def accessor(doc, binary, i):
    a = doc["accessors"][i]
    view = doc["bufferViews"][a["bufferView"]]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[a["type"]]
    dtype = {5126: np.float32, 5123: np.uint16, 5122: np.int16}[a["componentType"]]
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    arr = np.frombuffer(binary, dtype=dtype, count=a["count"] * width, offset=start)
    if a.get("normalized"):
        # Reduced LINEAR rotation keys are normalized shorts: glTF reads max(c / 32767, -1).
        arr = np.maximum(arr.astype(np.float64) / 32767.0, -1.0)
    return arr.reshape(a["count"], width) if width > 1 else arr


def quat_matrix(q):
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def play(times, values, t, rotation):
    """What a LINEAR sampler plays at time t: lerp, or slerp on the short arc."""
    if len(times) == 1:
        return values[0]
    i = int(np.clip(np.searchsorted(times, t, side="right"), 1, len(times) - 1))
    a, b = values[i - 1].astype(float), values[i].astype(float)
    s = float(np.clip((t - times[i - 1]) / (times[i] - times[i - 1]), 0.0, 1.0))
    if not rotation:
        return a + (b - a) * s
    # Normalized 16-bit keys decode unit only to 1/32767: slerp the unit quaternions they stand
    # for (a dot product of two nearby keys a little over 1 would otherwise read as no turn).
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    if np.dot(a, b) < 0:
        b = -b
    theta = np.arccos(np.clip(np.dot(a, b), -1.0, 1.0))
    if theta < 1e-9:
        return a
    return (np.sin((1 - s) * theta) * a + np.sin(s * theta) * b) / np.sin(theta)


def joint_heads(doc, binary, t):
    """World positions of every joint node at time t, as a glTF player interpolates them."""
    nodes = doc["nodes"]
    local = {}
    anim = doc["animations"][0]
    for ch in anim["channels"]:
        s = anim["samplers"][ch["sampler"]]
        node, path = ch["target"]["node"], ch["target"]["path"]
        local.setdefault(node, {})[path] = (accessor(doc, binary, s["input"]), accessor(doc, binary, s["output"]))
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    skin = doc["skins"][0]["joints"]

    def world(j):
        tt, tv = local[j]["translation"]
        rt, rv = local[j]["rotation"]
        tr = play(tt, tv, t, False)
        q = play(rt, rv, t, True)
        r = quat_matrix(q / np.linalg.norm(q))
        if j in parent and parent[j] in skin:
            pr, pt = world(parent[j])
            return pr @ r, pr @ tr + pt
        return r, tr

    return {nodes[j]["name"]: world(j)[1] for j in skin}


def check_joint_status(extras, rows):
    """The scene's `joint_status` runs say, frame by frame, what joints.csv's status columns say."""
    runs = extras["joint_status"]
    assert sorted(runs) == sorted(JOINTS)
    for j in JOINTS:
        got = {}
        for a, b, s in runs[j]:
            assert a <= b and s in ("fitted", "carried", "unfitted"), (j, a, b, s)
            for f in range(a, b + 1):
                assert f not in got, (j, f)
                got[f] = s
        assert got == {r["frame"]: r["status"][j] for r in rows}, j
        # Runs are maximal: two neighbours never share a status.
        assert all(x[2] != y[2] for x, y in zip(runs[j], runs[j][1:])), j


def with_gaps(fit):
    """The fit with estimated joints written into joints.csv as the fit writes them: the elbow
    carried over frames 20-23, nothing placed over 40-44 (NaN), the manus tip not placed over
    60-62 (NaN, held on the forearm by the exports)."""
    path = fit / "joints.csv"
    with open(path, newline="") as f:
        table = list(csv.reader(f))
    header = table[0]
    col = {h: k for k, h in enumerate(header)}

    def mark(frames, joint, status):
        for fr in frames:
            r = table[1 + fr]
            r[col[f"{joint}_status"]] = status
            if status == "unfitted":
                for a in "xyz":
                    r[col[f"{joint}_{a}"]] = "NaN"

    mark(range(20, 24), "elbow", "carried")
    for j in JOINTS:
        mark(range(40, 45), j, "unfitted")
    mark(range(60, 63), "manus_tip", "unfitted")
    with open(path, "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows(table)
    # An edited fit on purpose: its manifest follows.
    reseal(fit)
    return fit


def test_joint_status_reaches_the_glb(wingfit, tmp_path):
    """Carried and unfitted joints are told apart in the glb's extras, and unfitted frames get no
    keyframes."""
    fit = with_gaps(run_capture(wingfit, tmp_path, None))
    out = tmp_path / "gaps.glb"
    wingfit("export", fit, "--out", out)
    issues = validate(out)["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:10]
    doc, binary = read_glb(out)
    extras = doc["scenes"][0]["extras"]
    rows = read_joints(fit / "joints.csv")
    check_joint_status(extras, rows)
    assert extras["joint_status"]["elbow"][:3] == [[0, 19, "fitted"], [20, 23, "carried"], [24, 39, "fitted"]]
    assert [f for f, x in enumerate(extras["fitted"]) if not x] == list(range(40, 45))
    # The skeleton is keyed where its pose was fitted or carried, never where it was not placed.
    anim = doc["animations"][0]
    skin = set(doc["skins"][0]["joints"])
    for ch in anim["channels"]:
        if ch["target"]["node"] not in skin:
            continue
        times = accessor(doc, binary, anim["samplers"][ch["sampler"]]["input"])
        if len(times) == 1:
            continue  # a constant channel: one key holds it
        keyed = {round(float(t) * 500) for t in times}
        assert keyed == set(posed_frames(rows)), doc["nodes"][ch["target"]["node"]]["name"]


def run_capture(wingfit, tmp_path, seed):
    if seed is None:
        session = ROOT / "examples" / "sample" / "session.toml"
    else:
        wingfit("synth", "--rig", RIG, "--seed", seed, "--out", tmp_path / "cap")
        session = tmp_path / "cap" / "session.toml"
    wingfit("run", session, "--out", tmp_path / "fit")
    return tmp_path / "fit"


@pytest.mark.parametrize("seed", [None, 2, 3])
def test_glb_is_valid_and_follows_the_fit(wingfit, tmp_path, seed):
    fit = run_capture(wingfit, tmp_path, seed)
    wingfit("export", fit, "--format", "gltf", "--out", tmp_path / "wing.gltf")
    for f in (fit / "wing.glb", tmp_path / "wing.gltf"):
        issues = validate(f)["issues"]
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:10]

    doc, binary = read_glb(fit / "wing.glb")
    extras = doc["scenes"][0]["extras"]
    assert extras["units"] == "m" and extras["fps"] == 500
    fitted = [i for i, f in enumerate(extras["fitted"]) if f]
    rows = read_joints(fit / "joints.csv")
    assert len(extras["fitted"]) == len(rows)
    assert fitted == posed_frames(rows)
    check_joint_status(extras, rows)
    # Humerus, forearm and manus heads are the shoulder, elbow and wrist: compare at several frames.
    worst = 0.0
    for frame in fitted[:: max(1, len(fitted) // 7)]:
        heads = joint_heads(doc, binary, frame / 500)
        for name, joint in BONE_HEADS:
            x, y, z = rows[frame][joint]
            want = np.array([x, z, -y])  # the capture's Z-up in glTF's Y-up
            worst = max(worst, float(np.max(np.abs(heads[exported(name)] - want))))
    assert worst < 1e-5, f"joint heads off by {worst} m"
    # One glTF camera per session camera, placed where the DLT's camera centre is.
    cams = json.loads((fit / "cameras.json").read_text())
    nodes = {n["name"]: n for n in doc["nodes"] if "camera" in n}
    assert len(doc["cameras"]) == len(cams) == len(nodes)
    for c in cams:
        x, y, z = c["decomposition"]["centre"]
        assert np.allclose(nodes[f"camera {c['name']}"]["translation"], [x, z, -y], atol=1e-5)
    # Marker empties carry the provenance of every keyed sample, as runs of frames, and agree with
    # markers.csv.
    # One skin drives the bones, the feathers, the marker mesh and the wing surface, so Blender makes one armature.
    skinned = {n["name"]: n["skin"] for n in doc["nodes"] if "skin" in n}
    assert set(skinned) == {"wing bones", "wing feathers", "marker mesh", "wing surface"} and len(set(skinned.values())) == 1, skinned
    group = next(n for n in doc["nodes"] if n.get("name") == "markers")
    markers = [doc["nodes"][i] for i in group["children"]]
    assert markers
    with open(fit / "markers.csv") as f:
        table = list(csv.reader(f))
    header, body = table[0], table[1:]
    for n in markers:
        landmark = n["extras"]["landmark"]
        col = header.index(f"{landmark}_provenance")
        want = {i: r[col] for i, r in enumerate(body) if r[col] != "missing"}
        got = {f: p for a, b, p in n["extras"]["provenance_runs"] for f in range(a, b + 1)}
        assert got == want, landmark


def read_body(path):
    """body.csv: per frame the body reference and its forward, left and up axes, on the capture's axes."""
    with open(path, newline="") as f:
        return [{k: np.array([float(r[f"{k}_{a}"]) for a in "xyz"]) for k in ("reference", "forward", "left", "up")} for r in csv.DictReader(f)]


@pytest.mark.parametrize("seed", [None, 2])
def test_the_full_bird_mirrors_the_fitted_wing_in_the_sagittal_plane(wingfit, tmp_path, seed):
    """`--bilateral mirror`: the other wing is the fitted one reflected in the body's sagittal
    plane (through body.csv's reference, moved along its left axis to the midline the extras
    state), joint for joint and frame for frame; the body bone follows body.csv; the mirrored
    joints and the tail say they were not measured."""
    fit = run_capture(wingfit, tmp_path, seed)
    out = tmp_path / "bird.glb"
    wingfit("export", fit, "--bilateral", "mirror", "--out", out)
    issues = validate(out)["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:10]
    doc, binary = read_glb(out)
    bird = doc["scenes"][0]["extras"]["full_bird"]
    nodes = {n["name"]: n for n in doc["nodes"]}
    right = [n for n in nodes if n.endswith(".R")]
    assert len(right) == 21 and sorted(bird["mirrored_joints"]) == sorted(n[:-2] + ".L" for n in right)
    assert all(nodes[n[:-2] + ".L"]["extras"]["estimated"] == "mirrored" for n in right)
    assert nodes["tail"]["extras"]["estimated"] == "drawn" and "estimated" not in nodes["humerus.R"]["extras"]
    assert any(n.get("name") == "bird body" and "mesh" in n for n in doc["nodes"])
    body = read_body(fit / "body.csv")
    rows = read_joints(fit / "joints.csv")
    worst, worst_body, checked = 0.0, 0.0, 0
    for frame in posed_frames(rows)[::7]:
        heads = joint_heads(doc, binary, frame / 500)
        b = body[frame]
        o = b["reference"] + bird["midline_left_m"] * b["left"]
        n = b["left"]
        for name in right:
            p = heads[name]
            p = np.array([p[0], -p[2], p[1]])  # glTF's Y up back to the capture's Z up
            want = p - 2 * np.dot(p - o, n) * n
            q = heads[name[:-2] + ".L"]
            worst = max(worst, float(np.abs(np.array([q[0], -q[2], q[1]]) - want).max()))
        r = b["reference"]
        worst_body = max(worst_body, float(np.abs(heads["body"] - np.array([r[0], r[2], -r[1]])).max()))
        checked += 1
    print(f"full bird, seed {seed}: mirrored joints within {worst:.1e} m of the fitted ones reflected over {checked} frames (midline {1e3 * bird['midline_left_m']:.1f} mm from the reference, from the {bird['midline_from']}); body bone within {worst_body:.1e} m of body.csv")
    assert checked >= 8 and worst < 1e-6 and worst_body < 1e-6, (worst, worst_body)


def rest_globals(doc):
    """Each skin joint's rest (bind) rotation and position, from the nodes' own transforms."""
    nodes = doc["nodes"]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    out = {}

    def world(j):
        if j not in out:
            n = nodes[j]
            r, t = quat_matrix(np.array(n.get("rotation", [0, 0, 0, 1]))), np.array(n.get("translation", [0, 0, 0]))
            if j in parent:
                pr, pt = world(parent[j])
                r, t = pr @ r, pr @ t + pt
            out[j] = (r, t)
        return out[j]

    return {nodes[j]["name"]: world(j) for j in doc["skins"][0]["joints"]}


def vane_ratios(doc, binary, sides):
    """Each feather's leading over trailing vane width in the rest pose, on the wings `sides`
    ("R", "L"), asserting that the narrow vane leads (forward and out) on every one."""
    feathers = next(m for m in doc["meshes"] if m["name"] == "wing feathers")["primitives"][0]
    pos = accessor(doc, binary, feathers["attributes"]["POSITION"])
    jnt = accessor(doc, binary, feathers["attributes"]["JOINTS_0"])[:, 0]
    rest = rest_globals(doc)
    skin = doc["skins"][0]["joints"]
    names = [doc["nodes"][j]["name"] for j in skin]
    ratios = []
    for side in sides:
        # Forward and out for this wing, in glTF's Y up: the capture's +x, and -y (right) or +y (left).
        ahead = np.array([1.0, 0.0, 1.0 if side == "R" else -1.0])
        for k in range(1, 10):
            for f in (f"p{k}.{side}", f"s{k}.{side}"):
                r, head = rest[f]
                axis = r[:, 1]
                up = np.array([0.0, 1.0, 0.0])
                across = np.cross(axis, up)
                across /= np.linalg.norm(across)
                if np.dot(across, ahead) < 0:
                    across = -across
                v = pos[jnt == names.index(f)] - head
                lead, trail = float((v @ across).max()), float(-(v @ across).min())
                ratios.append(lead / trail)
                assert lead < 0.6 * trail, (f, lead, trail)
    return ratios


@pytest.mark.parametrize("bilateral", [False, True])
def test_feathers_are_vanes_with_the_narrow_vane_leading_and_meshes_have_materials(wingfit, tmp_path, bilateral):
    """Every mesh has a plain PBR material (the feathers' and the surface's two-sided). Each
    feather is a vane: in the rest pose its narrow (outer) vane is on its leading side, forward and
    out, and its broad one behind, on the fitted wing and (with `--bilateral mirror`) on the
    mirrored one, which a mirror image that forgot to flip the vanes would have backwards."""
    fit = run_capture(wingfit, tmp_path, None)
    out = tmp_path / "w.glb"
    wingfit("export", fit, "--out", out, *(["--bilateral", "mirror"] if bilateral else []))
    issues = validate(out)["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:10]
    doc, binary = read_glb(out)
    materials = doc["materials"]
    for mesh in doc["meshes"]:
        for p in mesh["primitives"]:
            m = materials[p["material"]]
            assert m["pbrMetallicRoughness"]["metallicFactor"] == 0, m
            if mesh["name"] in ("wing feathers", "wing surface"):
                assert m["doubleSided"], m
    ratios = vane_ratios(doc, binary, ("R", "L") if bilateral else ("R",))
    print(f"vanes ({'both wings' if bilateral else 'fitted wing'}): leading over trailing vane width {min(ratios):.2f}-{max(ratios):.2f} over {len(ratios)} feathers")
