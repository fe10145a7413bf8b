import csv
import json
import math
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]

# joints.csv's joints, in its column order, and the bones whose heads they are.
JOINTS = ("shoulder", "elbow", "wrist", "manus_tip")
BONE_HEADS = [("humerus", "shoulder"), ("forearm", "elbow"), ("manus", "wrist")]


def exported(bone, side="R", sep="."):
    """The name the exports give a rig bone or feather of one wing: `humerus.R` in glTF, BVH and
    Blender, `humerus_R` in USD (a joint path has no dots). The body bone has no side."""
    return bone if bone == "body" else f"{bone}{sep}{side}"


def read_joints(path):
    """joints.csv by header name: one dict per frame with each joint's [x, y, z] (NaN where the
    joint was not placed) and, under "status", each joint's fitted, carried or unfitted."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [{**{j: [float(r[f"{j}_{a}"]) for a in "xyz"] for j in JOINTS}, "frame": int(r["frame"]), "status": {j: r[f"{j}_status"] for j in JOINTS}} for r in rows]


def posed_frames(rows):
    """The frames the exports pose: shoulder, elbow and wrist all placed (a manus tip that was not
    is held on the forearm)."""
    return [i for i, r in enumerate(rows) if all(r["status"][j] != "unfitted" and not math.isnan(r[j][0]) for j in JOINTS[:3])]


def wingfit_bin():
    return os.environ.get("WINGFIT_BIN", str(ROOT / "target" / "release" / "wingfit"))


def run_wingfit(*args, check=True):
    """The wingfit binary run with `args`: its completed process, asserted a success unless
    `check` is False. For module-scoped fixtures, which cannot take the `wingfit` fixture."""
    p = subprocess.run([wingfit_bin(), *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"wingfit {' '.join(map(str, args))} failed:\n{p.stderr}")
    return p


@pytest.fixture
def wingfit():
    return run_wingfit


# The Blender lines the add-on is tested on (the manifest's range runs from the first to the
# last): the LTS lines 4.2 and 4.5, and 5.0. tests/run_all.sh installs each one's bpy (Blender as a
# Python module) from tests/python/requirements-blender-LINE.txt into .venv-blender-LINE, a venv
# of its own: bpy bundles its own USD, which must not meet usd-core's.
BLENDER_LINES = ("4.2", "4.5", "5.0")


def blender_python(line):
    """The Python of the venv holding bpy for one Blender line. A missing venv fails under CI=true
    (run_all.sh makes every line's); elsewhere it skips with the reason."""
    py = ROOT / f".venv-blender-{line}" / "bin" / "python"
    if py.exists():
        return py
    message = f"{py} is missing (Blender {line}): tests/run_all.sh makes it"
    if os.environ.get("CI") == "true":
        pytest.fail(message)
    pytest.skip(f"NOTICE: {message}")


def data_dir(folder):
    """A folder of ../shared/data (or $WINGFIT_DATA): fails under CI=true when missing, else skips."""
    root = pathlib.Path(os.environ.get("WINGFIT_DATA", ROOT.parent / "shared" / "data"))
    d = root / folder
    if d.is_dir():
        return d
    if os.environ.get("CI") == "true":
        pytest.fail(f"real data {d} is missing (set WINGFIT_DATA)")
    pytest.skip(f"NOTICE: real data {d} is missing (set WINGFIT_DATA)")


def reseal(fit):
    """Rewrites a fit directory's manifest.json for its files as they are now: for a test that
    edits a fit on purpose (the exporters refuse a fit whose files differ from their manifest)."""
    import hashlib
    import json

    path = pathlib.Path(fit) / "manifest.json"
    m = json.loads(path.read_text())
    for f in m["files"]:
        data = (pathlib.Path(fit) / f["name"]).read_bytes()
        f["bytes"] = len(data)
        f["sha256"] = hashlib.sha256(data).hexdigest()
    path.write_text(json.dumps(m, indent=2) + "\n")


def run_blender_check(line, script, tag, work, *args):
    """Runs one of the bpy check scripts (tests/python/SCRIPT) with the Python of a Blender line,
    in a Blender user folder of its own under `work` (so nothing is installed into the user's),
    and returns the JSON it prints on the line starting with `tag` and a space."""
    py = blender_python(line)
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(work / "blender_user")}
    p = subprocess.run([str(py), str(ROOT / "tests" / "python" / script), *map(str, args)], capture_output=True, text=True, timeout=600, env=env)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    out = json.loads(next(l for l in p.stdout.splitlines() if l.startswith(tag + " "))[len(tag) + 1 :])
    assert out["blender"].startswith(f"{line}."), f"{py} runs Blender {out['blender']}, not {line}"
    return out
