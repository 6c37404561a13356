"""Rigify's tail curl undone (addon/tail.py), in plain Python: the Euler part a Copy Rotation copies,
and the controls' own rotations that give back the solved ones once each copies its parent's."""

import numpy as np
import pytest

from spacetime_sketch.rotations import matrix_quaternions, quat_matrices
from spacetime_sketch.tail import TailLine, xz_part


def about(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    m = np.eye(3)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    m[i, i] = m[j, j] = c
    m[i, j], m[j, i] = -s, s
    return m


def euler_xyz(x, y, z):  # Blender's XYZ order: X applied first
    return about(2, z) @ about(1, y) @ about(0, x)


def test_the_rotations_about_the_axes_are_right_handed():
    # (a quarter turn about z takes x to y, about x takes y to z, about y takes z to x)
    np.testing.assert_allclose(about(2, np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(xz_part(euler_xyz(0, np.pi / 2, 0)[None], (True, True, True))[0] @ [0, 0, 1],
                               [1, 0, 0], atol=1e-12)


@pytest.mark.parametrize("angles", [(0.3, -0.5, 0.8), (-1.1, 0.9, 0.2), (0.0, 1.2, -2.5)])
def test_copying_every_axis_copies_the_rotation_and_copying_x_and_z_drops_y(angles):
    x, y, z = angles
    r = euler_xyz(x, y, z)[None]
    np.testing.assert_allclose(xz_part(r, (True, True, True)), r, atol=1e-12)
    np.testing.assert_allclose(xz_part(r, (True, False, True))[0], euler_xyz(x, 0.0, z), atol=1e-12)
    np.testing.assert_allclose(xz_part(r, (False, False, False))[0], np.eye(3), atol=1e-12)


@pytest.mark.parametrize("use", [(True, False, True), (True, True, True)])
def test_own_rotations_give_back_the_solved_ones_through_the_curl(use):
    rng = np.random.default_rng(7)
    frames, n = 5, 4
    axes = rng.normal(size=(frames, n, 3))
    axes /= np.linalg.norm(axes, axis=2, keepdims=True)
    angles = rng.uniform(0.05, 0.9, size=(frames, n))
    effective = np.concatenate([np.cos(angles / 2)[..., None], np.sin(angles / 2)[..., None] * axes], axis=2)
    master_r = euler_xyz(0.2, 0.1, -0.3)
    line = TailLine(mapping=None, use=[use] * n, master="m", master_r=master_r, visible=[], size=1.0)
    own = quat_matrices(line.own_rotations(effective))
    # Blender's curl, forward: each control's rotation is the copied part of its parent's, then its own.
    got = np.empty_like(own)
    for i in range(n):
        above = np.broadcast_to(master_r, own[:, 0].shape) if i == 0 else got[:, i - 1]
        got[:, i] = xz_part(above, use) @ own[:, i]
    np.testing.assert_allclose(got, quat_matrices(effective), atol=1e-10)
    # (and the curl matters: keying the solved rotations themselves would be wrong)
    assert np.abs(quat_matrices(effective) - own).max() > 0.05
    assert matrix_quaternions(own.reshape(-1, 3, 3)).shape == (frames * n, 4)


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_euler_angles_in_every_order_recompose_the_rotation_and_stay_continuous(order):
    from spacetime_sketch.rotations import euler_from_matrices

    def compose(euler):  # Blender: the first axis of the order applied first
        m = np.eye(3)
        for axis in ("XYZ".index(a) for a in order):
            m = about(axis, euler[axis]) @ m
        return m
    # A turn that sweeps past where the principal angles wrap (the first axis goes round 1.5 turns).
    t = np.linspace(0.0, 1.0, 200)
    first = "XYZ".index(order[0])
    truth = np.zeros((len(t), 3))
    truth[:, first] = 3.0 * np.pi * t
    truth[:, "XYZ".index(order[1])] = 0.4 * np.sin(5 * t)
    truth[:, "XYZ".index(order[2])] = 0.3 * t
    r = np.array([compose(e) for e in truth])
    got = euler_from_matrices(r, order)
    for f in range(len(t)):
        np.testing.assert_allclose(compose(got[f]), r[f], atol=1e-10)
    assert np.abs(np.diff(got, axis=0)).max() < 0.1  # no jump of 2 pi or to the other solution
    np.testing.assert_allclose(got, truth, atol=1e-9)


def test_axis_angle_channels():
    from spacetime_sketch.rotations import axis_angle_from_quaternions
    q = np.array([[1.0, 0, 0, 0], [np.cos(0.4), 0, 0, np.sin(0.4)], [-np.cos(0.4), 0, 0, -np.sin(0.4)]])
    np.testing.assert_allclose(axis_angle_from_quaternions(q), [[0, 0, 1, 0], [0.8, 0, 0, 1], [0.8, 0, 0, 1]],
                               atol=1e-12)
