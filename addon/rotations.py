# SPDX-License-Identifier: GPL-3.0-or-later
"""Rotations and keyed channels as numpy arrays, with no bpy: quaternions (w x y z) to and from
matrices, local matrices to channels, quaternions made continuous, and the sparse key fit of a
block of controls' channels (the Rigify spine's and tail's, whose keys are not the core's own)."""

import numpy as np


def fit_channels(channels, tolerance, forced, size):
    """Sparse keys of keyed controls' channels (F, m, 10), as the core's result gives them ("sparse":
    frames, handles, channels (K, m, 10) value / left_value / right_value), fitted within `tolerance`
    of the line's length (size): the channels weighed by how far an error in them can move a joint (a
    quaternion component by twice the line's length, a scale by its length, a location by itself),
    the core's own key frames (contacts, parts, over-sketched keys) kept."""
    import spacetime_sketch_native as native
    dense = np.asarray(channels, dtype=np.float64)
    frames, m = dense.shape[0], dense.shape[1]
    weight = np.tile(np.r_[np.full(4, 2.0), np.ones(3), np.full(3, 1.0 / size)], m)
    fit = native.fit_sparse_keys(np.ascontiguousarray(dense.reshape(frames, -1) * weight), float(tolerance),
                                 [int(f) for f in (forced if forced is not None else ())])
    k = len(fit["frames"])

    def block(values):
        return (np.asarray(values) / weight).reshape(k, m, 10)
    channels = {"value": block(fit["values"]), "left_value": block(fit["left_value"]),
                "right_value": block(fit["right_value"])}
    out = {"frames": np.asarray(fit["frames"]), "left_frame": np.asarray(fit["left_frame"]),
           "right_frame": np.asarray(fit["right_frame"]), "channels": channels,
           "max_error": float(fit["max_error"]), "tolerance": tolerance}
    for name, (a, b) in {"rotation": (0, 4), "scale": (4, 7), "location": (7, 10)}.items():
        out[name] = {field: v[..., a:b] for field, v in channels.items()}
    return out


def quat_matrices(q):
    """(..., 4) unit quaternions w x y z as (..., 3, 3) rotation matrices."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


def matrix_quaternions(r):
    """(F, 3, 3) rotation matrices as (F, 4) quaternions w x y z (Shepperd's method, vectorized)."""
    m = r
    trace = np.trace(m, axis1=-2, axis2=-1)
    cands = np.stack([trace, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], -1)
    pick = np.argmax(cands, axis=-1)
    out = np.empty(r.shape[:-2] + (4,))
    d21, d02, d10 = m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]
    s01, s02, s12 = m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1]
    for p, diag in enumerate((None, 0, 1, 2)):
        at = pick == p
        if not at.any():
            continue
        if diag is None:
            s = 2.0 * np.sqrt(np.maximum(1.0 + trace[at], 1e-300))
            out[at] = np.column_stack([0.25 * s, d21[at] / s, d02[at] / s, d10[at] / s])
        elif diag == 0:
            s = 2.0 * np.sqrt(np.maximum(1.0 + m[at, 0, 0] - m[at, 1, 1] - m[at, 2, 2], 1e-300))
            out[at] = np.column_stack([d21[at] / s, 0.25 * s, s01[at] / s, s02[at] / s])
        elif diag == 1:
            s = 2.0 * np.sqrt(np.maximum(1.0 + m[at, 1, 1] - m[at, 0, 0] - m[at, 2, 2], 1e-300))
            out[at] = np.column_stack([d02[at] / s, s01[at] / s, 0.25 * s, s12[at] / s])
        else:
            s = 2.0 * np.sqrt(np.maximum(1.0 + m[at, 2, 2] - m[at, 0, 0] - m[at, 1, 1], 1e-300))
            out[at] = np.column_stack([d10[at] / s, s02[at] / s, s12[at] / s, 0.25 * s])
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def basis_channels(basis):
    """(F, 4, 4) local matrices (rotation . scale, no shear) as (F, 10) channels: w x y z, scale, location."""
    linear = basis[:, :3, :3]
    scale = np.linalg.norm(linear, axis=1)                       # column norms
    rotation = linear / scale[:, None, :]
    out = np.empty((basis.shape[0], 10))
    out[:, :4] = matrix_quaternions(rotation)
    out[:, 4:7] = scale
    out[:, 7:] = basis[:, :3, 3]
    return out


def chain_rotations(local_r, rest_r, root_r=None):
    """(F, n, 3, 3) the armature-space rotations of a plain chain's bones (each inheriting its parent's
    rotation) from their local rotations (F, n, 3, 3) and rest rotations (n, 3, 3); root_r: (F, 3, 3)
    what carries the first bone's rest frame (its parent's pose over its rest), else the identity."""
    out = np.empty_like(local_r)
    out[:, 0] = (rest_r[0] if root_r is None else root_r @ rest_r[0]) @ local_r[:, 0]
    for k in range(1, local_r.shape[1]):
        out[:, k] = out[:, k - 1] @ (rest_r[k - 1].T @ rest_r[k]) @ local_r[:, k]
    return out


def make_continuous(q):
    """Quaternions (F, m, 4) made continuous over the frames (each the sign nearer the one before),
    the first with w >= 0, in place."""
    first = np.where(q[0, :, 0] < 0.0, -1.0, 1.0)
    q[0] *= first[:, None]
    if len(q) > 1:
        flips = np.einsum("fmk,fmk->fm", q[1:], q[:-1]) < 0.0      # (F - 1, m): against the one before
        sign = np.cumprod(np.where(flips, -1.0, 1.0), axis=0)
        q[1:] *= sign[:, :, None]


EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def euler_from_matrices(r, order):
    """(F, 3, 3) rotation matrices as Blender's Euler angles (F, 3) [x, y, z] in rotation mode
    `order` ('XYZ': X applied first, R = Rz . Ry . Rx), each frame's the solution nearest the frame
    before (as Blender's compatible Euler: the other solution of the same rotation, and turns of 2 pi,
    chosen so the angles stay continuous), the first frame's the principal one (middle angle in
    [-pi/2, pi/2])."""
    i, j, k = ("XYZ".index(a) for a in order)
    sign = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    a = np.arctan2(sign * r[:, k, j], r[:, k, k])
    b = np.arcsin(np.clip(-sign * r[:, k, i], -1.0, 1.0))
    c = np.arctan2(sign * r[:, j, i], r[:, i, i])
    first = np.column_stack([a, b, c])                       # angles about axes i, j, k
    second = np.column_stack([a + np.pi, np.pi - b, c + np.pi])
    out = np.empty_like(first)
    previous = None
    for f in range(len(first)):
        if previous is None:
            out[f] = first[f]
        else:
            candidates = [s + 2.0 * np.pi * np.round((previous - s) / (2.0 * np.pi)) for s in (first[f], second[f])]
            out[f] = min(candidates, key=lambda s: np.abs(s - previous).sum())
        previous = out[f]
    euler = np.empty_like(out)
    euler[:, [i, j, k]] = out
    return euler


def axis_angle_from_quaternions(q):
    """(F, 4) unit quaternions (w x y z, continuous over the frames) as Blender's axis-angle channels
    (F, 4): angle, then the axis (the identity: angle 0 about y, as Blender keeps it)."""
    q = q * np.where(q[:, :1] < 0.0, -1.0, 1.0)
    s = np.linalg.norm(q[:, 1:], axis=1)
    angle = 2.0 * np.arctan2(s, q[:, 0])
    axis = np.where(s[:, None] > 1e-12, q[:, 1:] / np.maximum(s, 1e-300)[:, None], [0.0, 1.0, 0.0])
    return np.column_stack([angle, axis])


def rotation_channels(q, mode):
    """(F, 4) quaternions as the rotation channels of a bone in rotation mode `mode`: (F, 4), the
    first 3 Euler angles (the fourth 0) for an Euler mode, angle and axis for AXIS_ANGLE, the
    quaternions themselves for QUATERNION."""
    q = np.asarray(q, dtype=np.float64)
    if mode == 'QUATERNION':
        return q.copy()
    if mode == 'AXIS_ANGLE':
        return axis_angle_from_quaternions(q)
    out = np.zeros_like(q)
    out[:, :3] = euler_from_matrices(quat_matrices(q), mode)
    return out
