"""The pybind11 module on plain Python: arrays in and out, errors as ValueError."""

import json
import os
import tomllib

import numpy as np
import pytest

import spacetime_sketch_native as native

from conftest import SOURCE


def chain_rest(n=3, length=1.0):
    """n bones along +Y from the origin: Blender's matrix_local of a bone pointing along +Y is identity."""
    rest = np.repeat(np.eye(4)[None], n, axis=0)
    rest[:, 1, 3] = np.arange(n) * length
    return rest, np.full(n, length)


def ortho_camera_looking_down_minus_x(frames, distance=20.0):
    # Camera axes in world: right = +Y, up = +Z, looking along -X (camera -Z = world -X).
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = (0, 1, 0), (0, 0, 1), (1, 0, 0)
    m[0, 3] = distance
    return np.repeat(m[None], frames, axis=0)


RIG_KEYS = {"rest_as", "length", "inherit_scale", "inherit_rotation", "local_location", "connected", "common",
            "root_parent_pose_as", "root_parent_rest_as", "world_from_armature", "world_from_camera",
            "orthographic", "joints", "bone_stretch"}
BASE_KEYS = {"delta_time", "timing", "stretch", "max_stretch", "behavior"}


def rig(frames=10, n=3, **kw):
    rest, length = chain_rest(n)
    out = dict(rest_as=rest, length=length, inherit_scale=[True] + [False] * (n - 1), world_from_armature=np.eye(4),
               world_from_camera=ortho_camera_looking_down_minus_x(frames), orthographic=True)
    out.update(kw)
    return out


def bake(stroke, frames=10, n=3, layers=(), **kw):
    """A curve's bake through native.bake; kw go to the rig, the base or the call, by name."""
    rig_kw = {k: v for k, v in kw.items() if k in RIG_KEYS}
    base = {"kind": "curve", "stroke_ws": stroke, **{k: v for k, v in kw.items() if k in BASE_KEYS}}
    call = {k: v for k, v in kw.items() if k not in RIG_KEYS and k not in BASE_KEYS}
    return native.bake(rig(frames, n, **rig_kw), base, list(layers), **call)


def line(n=20, length=12.0):
    return np.column_stack([np.zeros(n), np.linspace(0, length, n), np.zeros(n)])


def test_version_matches_the_manifest():
    with open(os.path.join(SOURCE, "blender_manifest.toml"), "rb") as f:
        assert native.__version__ == tomllib.load(f)["version"]


def test_shapes_and_travel_along_a_straight_line():
    r = bake(line(), frames=10)
    assert r["rotation"].shape == (10, 3, 4) and r["scale"].shape == (10, 3, 3)
    assert r["location"].shape == (10, 3, 3) and r["joints_as"].shape == (10, 4, 3)
    assert r["timing_source"] == "index" and r["body_ratio"] == pytest.approx(3.0 / 12.0)
    # On a straight line along the bones' own direction the chain only slides: identity rotations,
    # unit scale, root from y = 0 to y = 12 - 3.
    np.testing.assert_allclose(np.abs(r["rotation"][..., 0]), 1.0, atol=1e-12)
    np.testing.assert_allclose(r["scale"], 1.0, atol=1e-12)
    np.testing.assert_allclose(r["joints_as"][0, 0], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(r["joints_as"][-1, -1], [0, 12, 0], atol=1e-12)
    for arr in ("rotation", "scale", "location", "joints_as", "targets_vp"):
        assert np.isfinite(r[arr]).all()


def test_pen_timing_of_a_recorded_stroke(strokes_dir):
    with open(os.path.join(strokes_dir, "hops2_bursty.json")) as f:
        d = json.load(f)
    u, source, note, retimed, duration = native.clean_timing(np.array(d["position"]), np.array(d["delta_time"]))
    # Its bursts hold 87% of the drawing's time: timed by arc length, the drawing's duration kept.
    assert source == "arc length" and "bursts" in note and retimed > 0
    assert 0 < duration <= 1.01 * sum(d["delta_time"])
    assert u[0] == 0.0 and u[-1] == 1.0 and (np.diff(u) > 0).all()


def test_a_bake_says_when_bursts_had_it_timed_by_arc_length(strokes_dir):
    for name, notice in (("hops2_bursty", True), ("loops2_steady", False)):
        with open(os.path.join(strokes_dir, f"{name}.json")) as f:
            d = json.load(f)
        r = bake(np.array(d["position"]), frames=20, delta_time=np.array(d["delta_time"]), timing="pen")
        assert r["timing_source"] == ("arc length" if notice else "pen"), r["timing_note"]
        assert r["timing_notice"].startswith("Timed by arc length: the pen's times came in bursts") == notice
        assert notice or r["timing_notice"] == ""


@pytest.mark.parametrize("stroke, kw, message", [
    (line(1), {}, "1 point; at least 2"),
    (line(), {"world_from_camera": np.zeros((0, 4, 4))}, "no frames"),
    (line(5, 2.0), {}, "shorter than the body"),
    (np.zeros((5, 2)), {}, "wrong shape"),
    (line(), {"delta_time": np.zeros(3)}, "delta_time"),
    (line(), {"inherit_scale": [True]}, "one entry per bone"),
    (line(), {"timing": "pens"}, "timing must be one of pen, index, arc"),
    (line(), {"behavior": "hop"}, "behavior must be one of"),
])
def test_bad_input_raises_value_error(stroke, kw, message):
    with pytest.raises(ValueError, match=message):
        bake(stroke, **kw)


def arc(n=120, radius=40.0):
    a = np.linspace(np.pi, 0.0, n)
    return np.column_stack([np.zeros(n), radius * np.cos(a), 0.6 * radius * np.sin(a)])


def test_results_do_not_depend_on_the_threads():
    default = native.max_threads()
    try:
        native.set_max_threads(1)
        assert native.max_threads() == 1
        one = bake(arc(), frames=250, n=32, key_tolerance=0.002)
        native.set_max_threads(4)
        several = bake(arc(), frames=250, n=32, key_tolerance=0.002)
    finally:
        native.set_max_threads(0)
    assert native.max_threads() == default
    for name in ("channels", "joints_as", "targets_vp"):
        np.testing.assert_array_equal(one[name], several[name])
    np.testing.assert_array_equal(one["sparse"]["frames"], several["sparse"]["frames"])
    np.testing.assert_array_equal(one["sparse"]["channels"]["value"], several["sparse"]["channels"]["value"])


@pytest.mark.parametrize("value, expected", [("1", 1), ("3", 3), ("99", 4)])
def test_threads_from_the_environment(value, expected):
    import subprocess
    import sys
    env = dict(os.environ, SPACETIME_SKETCH_THREADS=value)
    out = subprocess.run([sys.executable, "-c", "import spacetime_sketch_native as n; print(n.max_threads())"],
                         env=env, capture_output=True, text=True, check=True)
    assert int(out.stdout) == expected


def test_a_kept_result_is_not_overwritten_by_the_next_bake():
    # Result buffers are reused by later bakes only once their arrays are gone.
    first = bake(arc(), frames=60, n=8)
    kept = {name: first[name].copy() for name in ("channels", "joints_as", "targets_vp")}
    views = {name: first[name] for name in kept}
    del first
    for _ in range(3):  # same sizes, another stroke: would land in the same buffers if they were free
        other = bake(arc(radius=50.0), frames=60, n=8)
        assert not np.array_equal(other["channels"], kept["channels"])
    for name, array in views.items():
        np.testing.assert_array_equal(array, kept[name])
    # Freed buffers are reused, and the results are the same as from fresh memory.
    del views, other
    again = bake(arc(), frames=60, n=8)
    for name in kept:
        np.testing.assert_array_equal(again[name], kept[name])


def assert_same_result(a, b):
    assert a.keys() == b.keys()
    for name in ("channels", "joints_as", "targets_vp", "line_vp", "u"):
        np.testing.assert_array_equal(a[name], b[name])
    for name in ("fallbacks", "out_of_reach", "body_ratio", "parts", "contacts", "line_corners"):
        assert a[name] == b[name]
    if "sparse" in a:
        np.testing.assert_array_equal(a["sparse"]["frames"], b["sparse"]["frames"])
        np.testing.assert_array_equal(a["sparse"]["channels"]["value"], b["sparse"]["channels"]["value"])


@pytest.mark.parametrize("kw", [{}, {"key_tolerance": 0.002}], ids=["dense", "sparse"])
def test_a_background_bake_gives_the_same_result(kw):
    pending = bake(arc(), frames=250, n=32, background=True, **kw)
    assert isinstance(pending, native.PendingBake)
    in_background = pending.result()
    assert pending.done()
    at_once = bake(arc(), frames=250, n=32, **kw)
    assert_same_result(in_background, at_once)
    with pytest.raises(RuntimeError, match="already taken"):
        pending.result()


@pytest.mark.parametrize("kw", [{}, {"key_tolerance": 0.002}], ids=["dense", "sparse"])
def test_a_bake_solved_in_steps_gives_the_same_result(kw):
    # (the panel's long Bake: a few frames a step, then finished in the background)
    stepped = native.bake_in_steps(rig(250, 32), {"kind": "curve", "stroke_ws": arc()}, **kw)
    assert isinstance(stepped, native.SteppedBake)
    assert (stepped.frames, stepped.solved) == (250, 0)
    assert [stepped.solve_next(100) for _ in range(2)] == [100, 200]
    assert stepped.solved == 200
    pending = stepped.finish()  # (the 50 frames left solved there)
    assert isinstance(pending, native.PendingBake)
    in_steps = pending.result()
    at_once = bake(arc(), frames=250, n=32, **kw)
    assert_same_result(in_steps, at_once)
    with pytest.raises(RuntimeError, match="already finished"):
        stepped.solve_next(1)


def test_bad_input_is_refused_before_a_bake_in_steps_starts():
    with pytest.raises(ValueError, match="shorter than the body"):
        native.bake_in_steps(rig(), {"kind": "curve", "stroke_ws": line(5, 2.0)})


def key_lines_base(frames=(0.0, 1.0)):
    keys = [np.column_stack([np.zeros(5), np.linspace(0, 3, 5), z * np.linspace(0, 1, 5) ** 2]) for z in (0.0, 1.0)]
    return {"kind": "key_lines", "lines_ws": keys, "t": np.array(frames),
            "world_from_camera": ortho_camera_looking_down_minus_x(2)}


def test_a_background_keyframed_bake_gives_the_same_result():
    in_background = native.bake(rig(24), key_lines_base(), background=True).result()
    at_once = native.bake(rig(24), key_lines_base())
    for name in ("channels", "joints_as", "targets_vp"):
        np.testing.assert_array_equal(in_background[name], at_once[name])


def test_bad_input_is_refused_before_a_background_bake_starts():
    # The input is checked when the bake is asked for, not when its result is taken.
    with pytest.raises(ValueError, match="shorter than the body"):
        bake(line(5, 2.0), background=True)


@pytest.mark.parametrize("background", [False, True])
def test_a_failing_solve_raises_value_error(background):
    native._fail_next_solve("the solve failed on purpose")
    with pytest.raises(ValueError, match="on purpose"):
        r = bake(arc(), frames=30, n=4, background=background)
        r.result()
    # The failure was for that bake only.
    assert_same_result(bake(arc(), frames=30, n=4, background=background).result() if background
                       else bake(arc(), frames=30, n=4), bake(arc(), frames=30, n=4))


def test_background_bakes_run_in_turn_and_each_gets_its_own_result():
    pending = [bake(arc(radius=r), frames=120, n=8, background=True) for r in (40.0, 50.0, 60.0)]
    results = [p.result() for p in reversed(pending)][::-1]
    for r, radius in zip(results, (40.0, 50.0, 60.0)):
        assert_same_result(r, bake(arc(radius=radius), frames=120, n=8))
    # A pending bake dropped without its result does not disturb the next ones.
    bake(arc(), frames=120, n=8, background=True)
    assert_same_result(bake(arc(), frames=120, n=8, background=True).result(), bake(arc(), frames=120, n=8))


def test_a_forked_child_runs_background_bakes_of_its_own():
    # The parent's background thread is not in the child (fork copies only the calling thread):
    # the child starts its own.
    expected = bake(arc(), frames=60, n=8, background=True).result()
    pid = os.fork()
    if pid == 0:  # the child: exit status 0 only if its background bake gives the parent's result
        import signal
        signal.alarm(30)  # a bake waiting for a thread that is not there ends the child (a failure)
        ok = False
        try:
            assert_same_result(bake(arc(), frames=60, n=8, background=True).result(), expected)
            ok = True
        finally:
            os._exit(0 if ok else 1)
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0


def test_a_background_bake_can_check_its_input_on_its_thread():
    # check_first=False: the caller goes on at once; bad input is raised by result().
    pending = bake(line(5, 2.0), background=True, check_first=False)
    with pytest.raises(ValueError, match="shorter than the body"):
        pending.result()
    # Shapes are still checked at the call.
    with pytest.raises(ValueError, match="wrong shape"):
        bake(np.zeros((5, 2)), background=True, check_first=False)
    with pytest.raises(ValueError, match="unknown key 'stroke'"):
        native.bake(rig(), {"kind": "curve", "stroke_ws": line(), "stroke": line()}, background=True,
                    check_first=False)
    assert_same_result(bake(arc(), frames=120, n=8, background=True, check_first=False).result(),
                       bake(arc(), frames=120, n=8))


@pytest.mark.parametrize("kw", [{}, {"key_tolerance": 0.002}], ids=["dense", "sparse"])
def test_constant_channels_are_told_before_the_key_fit(kw):
    pending = bake(arc(), frames=120, n=8, background=True, **kw)
    constant, value = pending.constant_channels()
    r = pending.result()
    channels = r["channels"].reshape(120, -1)
    np.testing.assert_array_equal(constant, (channels == channels[:1]).all(axis=0))
    np.testing.assert_array_equal(value, channels[0])
    assert constant.any() and not constant.all()  # the side scales stay 1 in stretch mode; turns vary


def test_constant_channels_raise_the_bakes_error():
    pending = bake(line(5, 2.0), background=True, check_first=False)
    with pytest.raises(ValueError, match="shorter than the body"):
        pending.constant_channels()
    with pytest.raises(ValueError, match="shorter than the body"):
        pending.result()


def test_misspelt_fields_are_refused_not_defaulted():
    with pytest.raises(ValueError, match="the rig has an unknown key 'bone_strech'"):
        native.bake(rig(bone_strech="rigid"), {"kind": "curve", "stroke_ws": line()})
    with pytest.raises(ValueError, match="the base needs 'stroke_ws'"):
        native.bake(rig(), {"kind": "curve"})
    with pytest.raises(ValueError, match="kind must be 'curve' or 'key_lines'"):
        native.bake(rig(), {"kind": "keys"})
    key = {"t": 0.5, "points_ws": line(5, 3.0), "world_from_camera": ortho_camera_looking_down_minus_x(1)[0],
           "interval": (0.4, 0.6)}
    with pytest.raises(ValueError, match="key 1 of layer 1 has an unknown key 'interval'"):
        native.bake(rig(), {"kind": "curve", "stroke_ws": line()}, [{"kind": "sketch", "keys": [key]}])


def sketched(t, points, **kw):
    return {"t": t, "points_ws": points, "world_from_camera": ortho_camera_looking_down_minus_x(1)[0], **kw}


def bent(n=7, y0=4.0, length=3.0, bend=0.8):
    y = np.linspace(y0, y0 + length, n)
    return np.column_stack([np.zeros(n), y, bend * np.sin(np.pi * (y - y0) / length)])


def test_a_sketched_key_puts_the_line_on_it_at_its_time():
    # 21 frames: t = 0.5 is frame 10. The line there is the key, resampled at the joints by arc length.
    layers = [{"kind": "sketch", "keys": [sketched(0.5, bent())]}]
    r = bake(line(), frames=21, layers=layers)
    key = bent()
    arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(key[:, 1:], axis=0), axis=1))])
    s = r["joint_parameters"] * arc[-1]
    expected = np.column_stack([np.interp(s, arc, key[:, 1]), np.interp(s, arc, key[:, 2])])
    np.testing.assert_allclose(r["targets_vp"][10], expected, atol=1e-12)
    (k,), = r["layer_keys"]
    assert k["t"] == 0.5 and k["start"] == pytest.approx(0.4) and k["end"] == pytest.approx(0.6)
    # line_at gives the same line without solving; with no layer applied, the base's.
    base = {"kind": "curve", "stroke_ws": line()}
    np.testing.assert_allclose(native.line_at(rig(21), base, layers, t=0.5), expected, atol=1e-12)
    np.testing.assert_allclose(native.line_at(rig(21), base, layers, t=0.5, layers_applied=0),
                               bake(line(), frames=21)["targets_vp"][10], atol=1e-12)
    # line_under: the line underneath a key at its time (here the base's), for a relative key's reference.
    np.testing.assert_allclose(native.line_under(rig(21), base, layers, layer=0, key=0),
                               bake(line(), frames=21)["targets_vp"][10], atol=1e-12)
    with pytest.raises(ValueError, match="key 2 of layer 1 is not there"):
        native.line_under(rig(21), base, layers, layer=0, key=1)
    # Sparse keys have a key at the over-sketched frame.
    sparse = bake(line(), frames=21, layers=layers, key_tolerance=0.002)["sparse"]
    assert 10 in set(sparse["frames"].tolist())


def test_the_test_hook_is_only_there_when_asked_for():
    import subprocess
    import sys
    probe = "import spacetime_sketch_native as n; print(hasattr(n, '_fail_next_solve'))"
    env = {k: v for k, v in os.environ.items() if k != "SPACETIME_SKETCH_TEST_HOOKS"}
    without = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    assert without.stdout.strip() == "False"
    with_hooks = subprocess.run([sys.executable, "-c", probe], env=dict(env, SPACETIME_SKETCH_TEST_HOOKS="1"),
                                capture_output=True, text=True, check=True)
    assert with_hooks.stdout.strip() == "True"


def test_line_joints_are_the_cores_in_line_order():
    """A line up a chain from its root: heads, then the last tail; a line down to its common ancestor
    (a tail named tip first): the tip's tail first, ending at the ancestor's head; parameters by rest
    length (or even)."""
    rest = np.repeat(np.eye(4)[None], 3, axis=0)
    for k in range(3):
        rest[k, 1, 3] = k  # bones along +Y, 1 long, connected
    refs, s = native.line_joints(rest, [1.0, 1.0, 1.0], 0)
    assert refs == [(0, "head"), (1, "head"), (2, "head"), (2, "tail")]
    np.testing.assert_allclose(s, [0.0, 1 / 3, 2 / 3, 1.0])
    down = rest[::-1].copy()  # the same bones, the tip first: the common ancestor last
    refs, s = native.line_joints(down, [1.0, 1.0, 1.0], 2)
    assert refs == [(0, "tail"), (0, "head"), (1, "head"), (2, "head")]
    _, even = native.line_joints(rest, [1.0, 1.0, 3.0], 0, even_joints=True)
    np.testing.assert_allclose(even, [0.0, 1 / 3, 2 / 3, 1.0])
    with pytest.raises(ValueError):
        native.line_joints(rest, [1.0, 1.0], 0)
