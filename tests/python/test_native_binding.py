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


def bake(stroke, frames=10, n=3, **kw):
    rest, length = chain_rest(n)
    args = dict(stroke_ws=stroke, delta_time=None, use_pen_timing=True, rest_as=rest, length=length,
                inherit_scale=[True] + [False] * (n - 1), root_parent_pose_as=np.eye(4),
                root_parent_rest_as=np.eye(4), world_from_armature=np.eye(4),
                world_from_camera=ortho_camera_looking_down_minus_x(frames), orthographic=True)
    args.update(kw)
    return native.bake_path_following(**args)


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
    u, source, note, retimed = native.clean_timing(np.array(d["position"]), np.array(d["delta_time"]))
    assert source == "pen" and retimed > 0
    assert u[0] == 0.0 and u[-1] == 1.0 and (np.diff(u) > 0).all()


@pytest.mark.parametrize("stroke, kw, message", [
    (line(1), {}, "1 point; at least 2"),
    (line(), {"world_from_camera": np.zeros((0, 4, 4))}, "no frames"),
    (line(5, 2.0), {}, "shorter than the body"),
    (np.zeros((5, 2)), {}, "wrong shape"),
    (line(), {"delta_time": np.zeros(3)}, "delta_time"),
    (line(), {"inherit_scale": [True]}, "one entry per bone"),
])
def test_bad_input_raises_value_error(stroke, kw, message):
    with pytest.raises(ValueError, match=message):
        bake(stroke, **kw)
