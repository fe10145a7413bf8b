"""glTF clip options: keyframe reduction within its bound, resampling, and a looping wingbeat."""

import numpy as np

from test_gltf import RIG, ROOT, accessor, joint_heads, play, read_glb, validate

SESSION = ROOT / "examples" / "sample" / "session.toml"


def channels(path):
    """{(node name, path): (times, values)} of the glb's animation."""
    doc, binary = read_glb(path)
    anim = doc["animations"][0]
    out = {}
    for ch in anim["channels"]:
        s = anim["samplers"][ch["sampler"]]
        name = doc["nodes"][ch["target"]["node"]]["name"]
        out[(name, ch["target"]["path"])] = (accessor(doc, binary, s["input"]), accessor(doc, binary, s["output"]))
    return doc, out


def test_keyframe_reduction_stays_within_its_bound(wingfit, tmp_path):
    fit = tmp_path / "fit"
    wingfit("run", SESSION, "--out", fit)
    full, reduced = tmp_path / "full.glb", tmp_path / "reduced.glb"
    wingfit("export", fit, "--out", full)
    wingfit("export", fit, "--out", reduced, "--max-error", 0.5)
    # The same options apply to the JSON form.
    wingfit("export", fit, "--format", "gltf", "--out", tmp_path / "reduced.gltf", "--max-error", 0.5)
    # CUBICSPLINE keys (their bound is checked in tests/keyframe_reduction.rs) are valid glTF too.
    cubic = tmp_path / "cubic.glb"
    wingfit("export", fit, "--out", cubic, "--max-error", 0.5, "--interpolation", "cubic")
    for f in (full, reduced, tmp_path / "reduced.gltf", cubic):
        issues = validate(f)["issues"]
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]
    _, a = channels(full)
    _, b = channels(reduced)
    assert a.keys() == b.keys()
    worst = {"translation": 0.0, "rotation": 0.0}
    for key, (t_full, v_full) in a.items():
        t_red, v_red = b[key]
        rotation = key[1] == "rotation"
        for t, v in zip(t_full, v_full):
            p = play(t_red, v_red, t, rotation)
            if rotation:
                err = np.degrees(2 * np.arccos(min(1.0, abs(float(np.dot(p / np.linalg.norm(p), v))))))
            else:
                err = 1e3 * float(np.linalg.norm(p - v))
            worst[key[1]] = max(worst[key[1]], err)
    # f32 storage adds a few micro-units to the bound.
    assert worst["translation"] <= 0.5 + 1e-3 and worst["rotation"] <= 0.5 + 1e-2, worst
    # The whole file: most of the sample's 100 frames are meshes, binds and the measured markers
    # (kept whole); the 3x of the skeleton's animation data on a 2,000-frame take is
    # tests/keyframe_reduction.rs's.
    ratio = full.stat().st_size / reduced.stat().st_size
    print(f"keyframe reduction: {full.stat().st_size} -> {reduced.stat().st_size} bytes ({ratio:.2f}x)")
    assert ratio > 1.1


def test_reduced_keys_of_a_long_take_are_valid_gltf(wingfit, tmp_path):
    """On a 2,000-frame take (the one tests/keyframe_reduction.rs measures) the reduced glb holds
    16-bit rotation keys and, with --interpolation cubic, CUBICSPLINE samplers: the Khronos
    validator accepts both without an error or a warning."""
    take, fit = tmp_path / "take", tmp_path / "fit"
    wingfit("synth", "--rig", RIG, "--generator", "independent", "--wind-tunnel", "--frames", 2000, "--no-footage", "--out", take)
    wingfit("run", take / "session.toml", "--out", fit)
    for name, extra, wanted in (("linear.glb", (), "LINEAR"), ("cubic.glb", ("--interpolation", "cubic"), "CUBICSPLINE")):
        glb = tmp_path / name
        wingfit("export", fit, "--out", glb, "--max-error", 0.5, *extra)
        issues = validate(glb)["issues"]
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]
        doc, _ = read_glb(glb)
        kinds = {s["interpolation"] for s in doc["animations"][0]["samplers"]}
        assert wanted in kinds, (name, kinds)
        assert any(a.get("normalized") and a["componentType"] == 5122 for a in doc["accessors"]), name


def test_resampling_and_a_seamless_loop(wingfit, tmp_path):
    fit = tmp_path / "fit"
    wingfit("run", SESSION, "--out", fit)
    half = tmp_path / "half.glb"
    wingfit("export", fit, "--out", half, "--fps", 250)
    _, ch = channels(half)
    times = ch[("humerus.R", "rotation")][0]
    assert np.allclose(np.diff(times), 1 / 250, atol=1e-6)

    loop = tmp_path / "loop.glb"
    wingfit("export", fit, "--out", loop, "--loop")
    issues = validate(loop)["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0
    doc, ch = channels(loop)
    assert doc["animations"][0]["name"] == "wingbeat loop"
    start, end = doc["scenes"][0]["extras"]["clip"]["loop_frames"]
    for (name, path), (t, v) in ch.items():
        if name.startswith("marker ") or len(t) == 1:
            continue  # markers are data; a one-key channel holds still, and loops trivially
        assert abs(t[0]) < 1e-6 and abs(t[-1] - (end - start) / 500) < 1e-6
        assert np.allclose(v[0], v[-1], atol=1e-6), (name, path)

    # Reduced, the loop still closes exactly: its first and last keys are held at its samples.
    reduced = tmp_path / "loop-reduced.glb"
    wingfit("export", fit, "--out", reduced, "--loop", "--max-error", 0.5)
    issues = validate(reduced)["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]
    _, red = channels(reduced)
    for (name, path), (t, v) in red.items():
        if name.startswith("marker ") or len(t) == 1:
            continue
        assert abs(t[0]) < 1e-6 and abs(t[-1] - (end - start) / 500) < 1e-6
        assert np.array_equal(v[0], v[-1]), (name, path, v[0], v[-1])
    # Every rotation key in the hemisphere of the one before, in the take and in the loop: an
    # importer that interpolates quaternion components (Blender's f-curves) would otherwise swing
    # the bone through every orientation between q and -q.
    for f in (fit / "wing.glb", loop, reduced):
        for (name, path), (t, v) in channels(f)[1].items():
            if path == "rotation" and len(t) > 1:
                v = np.asarray(v)
                assert ((v[1:] * v[:-1]).sum(axis=1) >= 0).all(), (f.name, name)


def test_a_loop_at_any_rate_and_time_scale_closes_on_its_period(wingfit, tmp_path):
    fit = tmp_path / "fit"
    wingfit("run", SESSION, "--out", fit)
    # 24 keys a second cannot show a 12.8 Hz wingbeat: refused, or exported with a warning.
    p = wingfit("export", fit, "--out", tmp_path / "a.glb", "--loop", "--fps", 24, check=False)
    assert p.returncode == 1 and "alias" in p.stderr and "--allow-alias" in p.stderr
    cases = [("aliased.glb", ["--fps", 24, "--allow-alias"], 1.0), ("slow.glb", ["--fps", 30, "--time-scale", 20], 20.0)]
    for name, args, scale in cases:
        out = tmp_path / name
        wingfit("export", fit, "--out", out, "--loop", *args)
        issues = validate(out)["issues"]
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]
        doc, ch = channels(out)
        start, end = doc["scenes"][0]["extras"]["clip"]["loop_frames"]
        period = (end - start) / 500 * scale
        t, v = ch[("humerus.R", "rotation")]
        # The last key is the period's end and repeats the first pose; the keys are evenly spaced
        # at the nearest rate that fits a whole number of them in the period.
        assert abs(t[0]) < 1e-6 and abs(t[-1] - period) < 1e-5, (name, t[-1], period)
        assert np.allclose(v[0], v[-1], atol=1e-5), name
        assert np.allclose(np.diff(t), period / (len(t) - 1), atol=1e-5)
        rate = int(args[1])
        assert abs((len(t) - 1) / period - rate) <= rate / (len(t) - 1) + 1e-9, (len(t), period)


def test_a_resampled_take_keeps_its_tail(wingfit, tmp_path):
    fit = tmp_path / "fit"
    wingfit("run", SESSION, "--out", fit)
    out = tmp_path / "take.glb"
    wingfit("export", fit, "--out", out, "--fps", 30)
    _, ch = channels(out)
    t, _ = ch[("humerus.R", "rotation")]
    # 100 frames at 500 fps end at 0.198 s; keys every 1/30 s reach it.
    assert np.allclose(np.diff(t), 1 / 30, atol=1e-6) and t[-1] >= 0.198 - 1e-6, t


def test_a_clip_only_export_holds_the_wing_and_nothing_else(wingfit, tmp_path):
    fit = tmp_path / "fit"
    wingfit("run", SESSION, "--out", fit)
    out = tmp_path / "clip.glb"
    wingfit("export", fit, "--out", out, "--loop", "--clip-only")
    issues = validate(out)["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]
    doc, ch = channels(out)
    names = {n.get("name") for n in doc["nodes"]}
    assert "markers" not in names and "marker mesh" not in names, names
    assert not doc.get("cameras"), doc.get("cameras")
    assert {"wing bones", "wing feathers", "wing surface"} <= names
    # Every channel drives a joint of the skin.
    skin = set(doc["skins"][0]["joints"])
    for c in doc["animations"][0]["channels"]:
        assert c["target"]["node"] in skin, doc["nodes"][c["target"]["node"]]["name"]
    # The full export of the same fit has them, so the option is what took them out.
    full = tmp_path / "full.glb"
    wingfit("export", fit, "--out", full, "--loop")
    full_names = {n.get("name") for n in read_glb(full)[0]["nodes"]}
    assert "markers" in full_names and "marker mesh" in full_names


def test_a_clip_for_engines_has_the_take_and_each_wingbeat(wingfit, tmp_path):
    """`--clip-only` without `--loop`: the take, then one looping animation per full wingbeat of
    report.json, each closing on its own period."""
    import json

    fit = tmp_path / "fit"
    wingfit("run", SESSION, "--out", fit)
    cycles = json.loads((fit / "report.json").read_text())["wingbeats"]["cycles"]
    assert cycles
    out = tmp_path / "engine.glb"
    wingfit("export", fit, "--out", out, "--clip-only")
    issues = validate(out)["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]
    doc, binary = read_glb(out)
    names = [a["name"] for a in doc["animations"]]
    assert names == ["take"] + [f"wingbeat {c['cycle']}" for c in cycles], names
    for a, c in zip(doc["animations"][1:], cycles):
        period = (c["end_frame"] - c["start_frame"]) / 500
        for ch in a["channels"]:
            s = a["samplers"][ch["sampler"]]
            t, v = accessor(doc, binary, s["input"]), accessor(doc, binary, s["output"])
            if len(t) == 1:
                continue
            assert abs(t[0]) < 1e-6 and abs(t[-1] - period) < 1e-6
            assert np.allclose(v[0], v[-1], atol=1e-6)


def test_in_place_takes_the_travel_out_and_keeps_the_bob(wingfit, tmp_path):
    """The body bone carries the flight (the sample's body follows its fitted straight path);
    in place it stands still, and the shoulder keeps its bob on it: each world joint head is the
    take's less the straight line, the bob being what the shoulder does off that line."""
    fit = tmp_path / "fit"
    wingfit("run", SESSION, "--out", fit)
    full, still = tmp_path / "full.glb", tmp_path / "in_place.glb"
    wingfit("export", fit, "--out", full)
    wingfit("export", fit, "--out", still, "--in-place")
    issues = validate(still)["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]
    _, a = channels(full)
    _, b = channels(still)
    (ta, pa), (tb, pb) = a[("body", "translation")], b[("body", "translation")]
    velocity = np.array([np.polyfit(ta, pa[:, k], 1)[0] for k in range(3)])
    print(f"body travel: {np.linalg.norm(velocity):.3f} m/s in the take, in place within {np.abs(pb - pb[0]).max():.1e} m of its start")
    assert np.linalg.norm(velocity) > 3 and np.abs(pb - pb[0]).max() < 1e-5
    doc_a, bin_a = read_glb(full)
    doc_b, bin_b = read_glb(still)
    worst, bob = 0.0, []
    for t in ta[::7]:
        ha, hb = joint_heads(doc_a, bin_a, t), joint_heads(doc_b, bin_b, t)
        for name in ("humerus.R", "forearm.R", "manus.R", "p9.R"):
            worst = max(worst, float(np.abs(ha[name] - velocity * (t - ta[0]) - hb[name]).max()))
        bob.append(hb["humerus.R"])
    bob = np.array(bob)
    print(f"in place: joint heads within {worst:.1e} m of the take less its line; the shoulder's bob spans {1e3 * np.ptp(bob, axis=0).max():.1f} mm")
    assert worst < 1e-5 and np.ptp(bob, axis=0).max() > 0.001
    # The markers move with the root: relative to it, nothing changed.
    marker = next(k for k in a if k[0].startswith("marker ") and k[1] == "translation")
    (tm, pm), (_, qm) = a[marker], b[marker]
    shift = pa - pb
    common = [i for i, t in enumerate(tm) if np.isclose(ta, t, atol=1e-6).any()]
    for i in common:
        j = int(np.argmin(np.abs(ta - tm[i])))
        assert np.allclose(pm[i] - qm[i], shift[j], atol=1e-5)
