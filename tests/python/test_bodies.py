"""The rigs' shipped body meshes are what rigs/meshes/make_bodies.py makes, closed and facing
outwards, in the axes and at the size rigs/README.md gives (X forward, Y left, Z up, metres)."""

import subprocess
import sys
import tomllib

import numpy as np

from conftest import ROOT

MESHES = ROOT / "rigs" / "meshes"


def test_the_shipped_bodies_are_the_scripts(tmp_path):
    subprocess.run([sys.executable, str(MESHES / "make_bodies.py"), str(tmp_path)], check=True)
    made = sorted(p.name for p in tmp_path.iterdir())
    assert made == sorted(p.name for p in MESHES.glob("*.obj")), made
    for name in made:
        assert (tmp_path / name).read_text() == (MESHES / name).read_text(), name


def read(path):
    v, f = [], []
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            v.append([float(x) for x in line.split()[1:]])
        elif line.startswith("f "):
            f.append([int(x) - 1 for x in line.split()[1:]])
    return np.array(v), f


def test_each_rig_body_is_closed_faces_out_and_is_its_birds_size():
    # (rig, whole length bill to tail tip in metres with the rig's tail, and the range it may be in)
    for rig_file, lo, hi in (("red_winged_blackbird.toml", 0.17, 0.23), ("pigeon.toml", 0.29, 0.37)):
        rig = tomllib.loads((ROOT / "rigs" / rig_file).read_text())
        v, faces = read(ROOT / "rigs" / rig["meshes"]["body"])
        edges = {}
        volume = 0.0
        for f in faces:
            for a, b in zip(f, f[1:] + f[:1]):
                edges[(a, b)] = edges.get((a, b), 0) + 1
            for i in range(1, len(f) - 1):
                volume += np.dot(v[f[0]], np.cross(v[f[i]], v[f[i + 1]])) / 6
        # Closed and consistently wound: every directed edge once, its reverse once.
        assert all(n == 1 and edges.get((b, a)) == 1 for (a, b), n in edges.items()), rig_file
        assert volume > 0, (rig_file, volume)
        tail = rig["tail"]
        whole = v[:, 0].max() - (tail["root"][0] - tail["length"])
        assert lo < whole < hi, (rig_file, whole)
        # The rig's tail starts where the mesh's script says it does (the rig copies it by hand),
        # behind the shoulders with the bill ahead of them.
        header = next(line for line in (ROOT / "rigs" / rig["meshes"]["body"]).read_text().splitlines() if "tail's root" in line)
        stated = [float(x) for x in header.split(":")[1].split()]
        assert np.allclose(stated, tail["root"], atol=5e-5), (rig_file, stated, tail["root"])
        assert v[:, 0].max() > 0 > tail["root"][0], rig_file
