"""Makes the default bird bodies the two rigs ship (rigs/meshes/*_body.obj).

    python3 rigs/meshes/make_bodies.py [OUT_DIR]   # default: beside this script

A body is a loft of elliptical cross-sections through a table of stations, each (forward,
half-width, top, bottom) in metres. The OBJ's axes are a rig body mesh's (rigs/README.md):
X forward, Y left, Z up, metres, the origin on the midline level with the shoulder joints. The
stations below are written in the frame their source uses and moved to that origin here.

Drawn, not measured: a body shape for looking at, sized from the numbers named per bird. Output
is deterministic (fixed rounding, no timestamps), so tests/python/test_bodies.py can check that the
shipped files are what this script makes.
"""

import math
import pathlib
import sys

# Rock pigeon 20_0300 of AvInertia (Harvey et al. 2022), dat_bird_curr in
# ../shared/data/pigeon-morphology. AvInertia's frame: origin at the torso's front on the
# midline (its VRP), x forward; heights here are up (AvInertia's z is down). From its fields:
# the torso and tail run 0.2308 m back from the VRP (torsotail_length) with the tail its last
# 0.1002 m (tail_length), so the torso ends at -0.1306; the widest point, 0.0446 m
# (body_width_max), is 0.0315 m back (x_loc_of_body_max); 0.0372 m wide at the legs, 0.0572 m
# back (body_width_at_leg_insert, x_loc_leg_insertion); the back 0.0153 m above the VRP and the
# body 0.0558 m deep there (z_dist_to_veh_ref_point_cm, body_height_max); the whole bird 0.31 m
# long (body_length_cm), so the bill's tip is 0.079 m ahead with the neck retracted
# (extend_neck False); the head 0.046 m long and 0.0248 m high (head_length, head_height). The
# shoulder (humeral insert) is 0.0093 m back and 0.0041 m up (x_/z_loc_humeral_insert).
# Stations between those numbers are drawn.
PIGEON = {
    "shoulder": (-0.0093, 0.0041),
    "stations": [
        (-0.1306, 0.0100, 0.0040, -0.0060),
        (-0.1000, 0.0150, 0.0080, -0.0200),
        (-0.0572, 0.0186, 0.0125, -0.0360),
        (-0.0315, 0.0223, 0.0153, -0.0405),
        (-0.0100, 0.0200, 0.0150, -0.0360),
        (0.0000, 0.0170, 0.0140, -0.0280),
        (0.0180, 0.0130, 0.0160, -0.0100),
        (0.0330, 0.0125, 0.0250, 0.0000),
        (0.0480, 0.0130, 0.0260, 0.0020),
        (0.0620, 0.0060, 0.0170, 0.0060),
        (0.0790, 0.0008, 0.0112, 0.0098),
    ],
    "tail_root": (-0.1306, 0.0),
}

# Red-winged blackbird: no body measurements here. The torso is the pigeon's scaled by the cube
# root of the mass ratio, (55 g / 260 g)^(1/3) = 0.6 (55 g: the middle of the 32-77 g that
# field guides give); the head and bill are a passerine's, sized so that with an 85 mm tail the
# bird is 0.20 m long (field guides: 17-23 cm).
K = 0.6
BLACKBIRD = {
    "shoulder": (-0.0093 * K, 0.0041 * K),
    "stations": [(x * K, w * K, t * K, b * K) for (x, w, t, b) in PIGEON["stations"][:6]]
    + [
        (0.0080, 0.0095, 0.0110, -0.0070),
        (0.0150, 0.0090, 0.0120, -0.0040),
        (0.0200, 0.0040, 0.0080, -0.0010),
        (0.0366, 0.0005, 0.0038, 0.0030),
    ],
    "tail_root": (-0.1306 * K, 0.0),
}

BIRDS = {"rock_pigeon_body.obj": PIGEON, "red_winged_blackbird_body.obj": BLACKBIRD}

AROUND = 24
PER_SPAN = 4  # rings per span between stations, for a smooth loft


def smooth(stations):
    """Rings between the stations by Catmull-Rom interpolation of each column."""
    n = len(stations)
    rings = []
    for i in range(n - 1):
        p0, p1, p2, p3 = (stations[max(0, min(n - 1, j))] for j in (i - 1, i, i + 1, i + 2))
        for s in range(PER_SPAN):
            t = s / PER_SPAN
            rings.append(
                tuple(
                    0.5
                    * (
                        2 * b
                        + (-a + c) * t
                        + (2 * a - 5 * b + 4 * c - d) * t * t
                        + (-a + 3 * b - 3 * c + d) * t**3
                    )
                    for a, b, c, d in zip(p0, p1, p2, p3)
                )
            )
    rings.append(stations[-1])
    return rings


def obj(bird, name):
    sx, sz = bird["shoulder"]
    rings = [(x - sx, w, t - sz, b - sz) for (x, w, t, b) in smooth(bird["stations"])]
    verts, faces = [], []
    for x, w, t, b in rings:
        zc, zr = (t + b) / 2, (t - b) / 2
        for k in range(AROUND):
            a = 2 * math.pi * k / AROUND
            verts.append((x, w * math.cos(a), zc + zr * math.sin(a)))
    # Caps: the torso's rear end and the bill's tip, each a fan on the ring's centre.
    x, _, t, b = rings[0]
    verts.append((x, 0.0, (t + b) / 2))
    rear = len(verts)
    x, _, t, b = rings[-1]
    verts.append((x, 0.0, (t + b) / 2))
    tip = len(verts)
    at = lambda r, k: r * AROUND + k % AROUND + 1  # OBJ indices from 1
    for r in range(len(rings) - 1):
        for k in range(AROUND):
            # Counter-clockwise seen from outside: a ring turns from left to up, about +X.
            faces.append((at(r, k), at(r, k + 1), at(r + 1, k + 1), at(r + 1, k)))
    for k in range(AROUND):
        faces.append((rear, at(0, k + 1), at(0, k)))
        faces.append((tip, at(len(rings) - 1, k), at(len(rings) - 1, k + 1)))
    tx, tz = bird["tail_root"]
    lines = [
        f"# {name}: made by rigs/meshes/make_bodies.py; drawn from the numbers it names.",
        "# Axes: X forward, Y left, Z up, metres; origin on the midline level with the shoulders.",
        f"# The tail's root in these axes: {tx - sx:.4f} 0 {tz - sz:.4f}",
        "o body",
    ]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in verts]
    lines += ["f " + " ".join(str(i) for i in f) for f in faces]
    return "\n".join(lines) + "\n"


def main():
    out = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path(__file__).parent
    out.mkdir(parents=True, exist_ok=True)
    for name, bird in BIRDS.items():
        (out / name).write_text(obj(bird, name))


if __name__ == "__main__":
    main()
