# SPDX-License-Identifier: GPL-3.0-or-later
"""Writing F-curve keys in bulk: one key per frame (LINEAR) or Bezier keys with given handles.

The Keyframe API used here is the same in Blender 4.3 to 5.2, so this module knows no versions.

Speed (tests/bench/blender_bake_bench.py measures it): per F-curve, one keyframe_points.add and
as few foreach_set calls as possible, each on an array of the type Blender stores: float32 for
co and the handles (float64 is converted item by item, 2.7x slower), uint8 for the enums
(interpolation, handle types, easing, type: Blender keeps them in bytes and copies a uint8 array
straight in, 6x faster than an int32 one, which goes item by item). Only the properties that
differ from what keyframe_points.add() gives a new key are written. Those defaults are fixed, not
taken from the user preferences (ED_keyframes_add, called by rna_FKeyframe_points_add, the same in
4.3 to 5.2): zeroed memory (handles at (0, 0), easing AUTO, type KEYFRAME, back/amplitude/period
0), the key and its handles selected, interpolation BEZIER, both handle types AUTO_CLAMPED. So the
F-curve's keys are cleared and added again, never overwritten in place: nothing of a replaced key
survives (an interpolation, handle type, handle, key type, easing or selection the user edited), and
a re-bake's keys are a fresh bake's, property for property.

A re-bake over keys on the same frames (what Live does after every stroke) is no exception: clearing
and adding the keys again is the cheapest way to leave them exactly as fresh ones. Measured per
F-curve of 250 keys (4.3 / 5.2): keyframe_points.clear + add 1.3 / 1.7 us, less than any one
property read or written in bulk: foreach_get or foreach_set of co, a handle or a selection flag
(arrays and bit flags go item by item) 4-5.5 / 8-10 us each, of a byte or float property 1-1.6 us.
So an in-place rewrite of every property a fresh key has costs 5x the clear, add and two writes (43
/ 69 us against 8 / 13 us), and reading the properties to write only those that differ costs as much
as writing them. What a re-bake saves instead is reading the old keys: when FCurve.range() (the
first and last keys' frames, one call, 0.2-0.3 us) lies inside the range written, every key is
replaced and nothing is read (Blender keeps keys in frame order: every edit sorts them). Only an
F-curve with keys beyond the range has its keys' frames read, and its kept keys all of theirs.

fc.update() (sort, recalculate handles) is not called on the fast path: the keys are written in
order, LINEAR keys are evaluated without their handles (as Blender's own bake,
bpy_extras.anim_utils, writes them), given Bezier handles are already where they belong, and
keyframe_points.add/clear tag the animation for re-evaluation themselves. Blender recalculates the
handles when the keys are edited (changing the interpolation included). When keys outside the
baked range are kept, every property of every key is written and fc.update() is called, so that
the kept keys' automatic handles follow their new neighbours (the slow path, only then).
"""

import bpy
import numpy as np

_KEY_FLOAT2 = ("co", "handle_left", "handle_right")
_KEY_ENUM = ("interpolation", "handle_left_type", "handle_right_type", "easing", "type")
_KEY_FLOAT = ("back", "amplitude", "period")
_KEY_BOOL = ("select_control_point", "select_left_handle", "select_right_handle")

_ENUM_VALUES = {}
_CONSTANTS = {}


def _enum_value(prop, identifier):
    key = (prop, identifier)
    if key not in _ENUM_VALUES:
        _ENUM_VALUES[key] = bpy.types.Keyframe.bl_rna.properties[prop].enum_items[identifier].value
    return _ENUM_VALUES[key]


def _constant(prop, identifier, count):
    """A cached read-only uint8 array of `count` times an enum's value (for foreach_set)."""
    key = (prop, identifier, count)
    array = _CONSTANTS.get(key)
    if array is None:
        if len(_CONSTANTS) > 64:
            _CONSTANTS.clear()
        array = np.full(count, _enum_value(prop, identifier), np.uint8)
        array.flags.writeable = False
        _CONSTANTS[key] = array
    return array


def _get(points, prop, count, width, dtype):
    buf = np.empty(count * width, dtype)
    points.foreach_get(prop, buf)
    return buf.reshape(count, width) if width > 1 else buf


def _read_keys(fc):
    """Every property of fc's keys that a kept key must keep, as arrays by property name."""
    points = fc.keyframe_points
    n = len(points)
    keys = {prop: _get(points, prop, n, 2, np.float32) for prop in _KEY_FLOAT2}
    keys.update({prop: _get(points, prop, n, 1, np.uint8) for prop in _KEY_ENUM})
    keys.update({prop: _get(points, prop, n, 1, np.float32) for prop in _KEY_FLOAT})
    keys.update({prop: _get(points, prop, n, 1, bool) for prop in _KEY_BOOL})
    return keys


def _check(frames, values, name):
    if frames.ndim != 1 or values.shape != frames.shape or len(frames) == 0:
        raise ValueError(f"{name}: frames and values must be two 1-D arrays of the same non-zero length")
    if (frames[1:] <= frames[:-1]).any():
        raise ValueError(f"{name}: frames must increase")


def _bounds(co):
    """[first - 0.5, last + 0.5] of keys co (K x 2, float32, in frame order): the range whose old keys
    a write of them replaces, in float32 (the keys' own type) as Python floats."""
    half = np.float32(0.5)
    return float(np.float32(co[0, 0]) - half), float(np.float32(co[-1, 0]) + half)


def _all_replaced(fc, lo, hi):
    """Whether every key of fc (it has some) lies in [lo, hi], read from its first and last keys'
    frames alone (FCurve.range(), one call: the keys are in frame order, between them)."""
    first, last = fc.range()
    return not (first < lo or last > hi)


def _write(fc, new):
    """Replaces fc's keys in [first - 0.5, last + 0.5] of new["co"] by the new keys.

    new: {property: array} of the new keys, holding only the properties that differ from
    keyframe_points.add()'s defaults (the others are written only when kept keys force every
    property of every key to be written).
    """
    points = fc.keyframe_points
    co = new["co"]
    n_new = len(co)
    n_old = len(points)
    old = None
    if n_old:
        lo, hi = _bounds(co)
        if not _all_replaced(fc, lo, hi):  # some key may be kept: the frames read
            old_frames = _get(points, "co", n_old, 2, np.float32)[:, 0]
            keep = (old_frames < lo) | (old_frames > hi)
            if keep.any():
                old = {prop: data[keep] for prop, data in _read_keys(fc).items()}
        points.clear()
    if old is None:  # fast path: fresh keys, only the properties that differ from the defaults
        points.add(n_new)
        for prop, data in new.items():
            points.foreach_set(prop, data.ravel())
        return
    full = dict(new)
    for prop, (value, dtype) in _defaults().items():
        if prop not in full:
            full[prop] = np.full((n_new, 2) if prop in _KEY_FLOAT2 else n_new, value, dtype)
    merged = {prop: np.concatenate([old[prop], full[prop]]) for prop in old}
    order = np.argsort(merged["co"][:, 0], kind="stable")
    points.add(len(order))
    for prop, data in merged.items():
        points.foreach_set(prop, np.ascontiguousarray(data[order]).ravel())
    fc.update()


def _defaults():
    """{property: (value, dtype)} of a key fresh from keyframe_points.add()."""
    return {"handle_left": (0.0, np.float32), "handle_right": (0.0, np.float32),
            "interpolation": (_enum_value("interpolation", 'BEZIER'), np.uint8),
            "handle_left_type": (_enum_value("handle_left_type", 'AUTO_CLAMPED'), np.uint8),
            "handle_right_type": (_enum_value("handle_right_type", 'AUTO_CLAMPED'), np.uint8),
            "easing": (_enum_value("easing", 'AUTO'), np.uint8),
            "type": (_enum_value("type", 'KEYFRAME'), np.uint8),
            "back": (0.0, np.float32), "amplitude": (0.0, np.float32), "period": (0.0, np.float32),
            "select_control_point": (True, bool), "select_left_handle": (True, bool),
            "select_right_handle": (True, bool)}


def replace_keys(fc, frames, values):
    """Puts one LINEAR key per frame on fc, replacing its keys in [frames[0] - 0.5, frames[-1] + 0.5]
    and keeping every key outside that range as it was (position, handles, interpolation, type).

    frames: F increasing floats (scene frames); values: F floats. The new keys' handles are
    AUTO_CLAMPED, placed by Blender when the keys are edited (a LINEAR curve does not use them).
    """
    frames = np.asarray(frames, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    _check(frames, values, "replace_keys")
    replace_keys_many([fc], frames, values[None])


def replace_keys_many(fcurves, frames, values):
    """replace_keys for many F-curves sharing their frames, in one pass: values is C x F, row c for
    fcurves[c]. The (frame, value) pairs of every F-curve are made in one float32 block; an F-curve
    without keys then costs one keyframe_points.add and two foreach_set calls."""
    frames = np.asarray(frames, dtype=np.float64)
    values = np.asarray(values)
    if frames.ndim != 1 or values.ndim != 2 or values.shape != (len(fcurves), len(frames)):
        raise ValueError("replace_keys_many: values must be C x F (one row per F-curve, one column per frame)")
    LinearKeys(fcurves, frames).write(values)


class LinearKeys:
    """replace_keys_many in two steps, so that the keys can be made before their values are known
    (a bake makes them while the core solves its frames). LinearKeys(fcurves, frames) adds the keys
    of every F-curve that has none, LINEAR, at (0, 0); write(values) then puts their frames and
    values in place, and replaces the keys of the other F-curves as replace_keys_many does. Until
    then the new keys are not meant to be seen; made gets, per F-curve, a function that clears them
    (see compat.discard)."""

    def __init__(self, fcurves, frames, made=None):
        self._fcurves = list(fcurves)
        self._frames = np.asarray(frames, dtype=np.float64)
        _check(self._frames, self._frames, "replace_keys_many")
        self._linear = _constant("interpolation", 'LINEAR', len(self._frames))
        self._ready = []  # per F-curve: its keyframe_points when its keys were added here, else None
        for fc in self._fcurves:
            points = fc.keyframe_points
            ready = len(points) == 0
            if ready:  # the fast path of _write, less the co written last
                points.add(len(self._frames))
                points.foreach_set("interpolation", self._linear)
                if made is not None:
                    made.append(points.clear)
            self._ready.append(points if ready else None)

    def write(self, values):
        """values: C x F, row c for fcurves[c]."""
        values = np.asarray(values)
        if values.shape != (len(self._fcurves), len(self._frames)):
            raise ValueError("replace_keys_many: values must be C x F (one row per F-curve, one column per frame)")
        co = np.empty((len(self._fcurves), len(self._frames), 2), np.float32)
        co[:, :, 0] = self._frames
        co[:, :, 1] = values
        lo, hi = _bounds(co[0]) if len(co) else (0.0, 0.0)
        count = len(self._frames)
        for fc, pairs, points in zip(self._fcurves, co, self._ready):
            if points is None:  # (keys there: _write's, the frames' bounds and the fast path inline)
                points = fc.keyframe_points
                if len(points):
                    if not _all_replaced(fc, lo, hi):
                        _write(fc, {"co": pairs, "interpolation": self._linear})
                        continue
                    points.clear()
                points.add(count)
                points.foreach_set("interpolation", self._linear)
            points.foreach_set("co", pairs.ravel())


def _bezier_arrays(fcurves, frames, values, handle_left, handle_right):
    """The checked float32 blocks replace_keys_bezier_many writes: (co, left, right) each C x K x 2,
    and the ALIGNED handle type for K keys."""
    frames = np.asarray(frames, dtype=np.float64)
    values = np.asarray(values)
    shape = (len(fcurves), len(frames))
    if values.shape != shape or np.shape(handle_left) != shape + (2,) or np.shape(handle_right) != shape + (2,):
        raise ValueError("replace_keys_bezier_many: values must be C x K and the handles C x K x 2")
    _check(frames, frames, "replace_keys_bezier_many")
    co = np.empty(shape + (2,), np.float32)
    co[:, :, 0] = frames
    co[:, :, 1] = values
    left = np.ascontiguousarray(handle_left, dtype=np.float32)
    right = np.ascontiguousarray(handle_right, dtype=np.float32)
    return co, left, right, _constant("handle_left_type", 'ALIGNED', len(frames))  # one value for both sides


def _write_bezier(fc, pairs, left, right, aligned):
    _write(fc, {"co": pairs, "handle_left": left, "handle_right": right, "handle_left_type": aligned,
                "handle_right_type": aligned})


def replace_keys_bezier_many(fcurves, frames, values, handle_left, handle_right):
    """replace_keys_bezier for many F-curves sharing their key frames, in one pass: values is C x K
    (row c for fcurves[c]); handle_left and handle_right are C x K x 2 (frame, value)."""
    co, left, right, aligned = _bezier_arrays(fcurves, frames, values, handle_left, handle_right)
    for fc, pairs, lh, rh in zip(fcurves, co, left, right):
        _write_bezier(fc, pairs, lh, rh, aligned)


class BezierKeys:
    """replace_keys_bezier_many in two steps, for a key count known only at the end (a sparse
    bake's keys are made while its key fit runs). BezierKeys(fcurves, count) adds `count` keys with
    ALIGNED handles to every F-curve that has none (a guess of the key count); write(...) then
    puts the keys in place: with the guess right, only positions and handles are written; keys are
    added (and every property written) where it was short, and the F-curve cleared and written
    anew where it was long. The other F-curves' keys are replaced as replace_keys_bezier_many
    does. made gets, per F-curve given keys here, a function that clears them (compat.discard)."""

    def __init__(self, fcurves, count, made=None):
        self._fcurves = list(fcurves)
        self._count = int(count)
        self._ready = []  # per F-curve: its keyframe_points when its keys were added here, else None
        aligned = _constant("handle_left_type", 'ALIGNED', self._count)
        for fc in self._fcurves:
            points = fc.keyframe_points
            ready = self._count > 0 and len(points) == 0
            if ready:
                points.add(self._count)
                points.foreach_set("handle_left_type", aligned)
                points.foreach_set("handle_right_type", aligned)
                if made is not None:
                    made.append(points.clear)
            self._ready.append(points if ready else None)

    def release(self, fc):
        """Takes fc's added keys back (it is to be written another way)."""
        k = self._fcurves.index(fc)
        if self._ready[k] is not None:
            self._ready[k].clear()
            self._ready[k] = None

    def write(self, fcurves, frames, values, handle_left, handle_right):
        """replace_keys_bezier_many(fcurves, ...), fcurves a subset of those given at first."""
        co, left, right, aligned = _bezier_arrays(fcurves, frames, values, handle_left, handle_right)
        ready = {id(fc): points for fc, points in zip(self._fcurves, self._ready)}
        count = co.shape[1]
        for fc, pairs, lh, rh in zip(fcurves, co, left, right):
            points = ready.get(id(fc))
            if points is None or self._count > count:  # not made here, or too many keys made
                if points is not None:
                    points.clear()
                _write_bezier(fc, pairs, lh, rh, aligned)
                continue
            if self._count < count:
                points.add(count - self._count)
                points.foreach_set("handle_left_type", aligned)
                points.foreach_set("handle_right_type", aligned)
            points.foreach_set("co", pairs.ravel())
            points.foreach_set("handle_left", lh.ravel())
            points.foreach_set("handle_right", rh.ravel())


def replace_keys_bezier(fc, frames, values, handle_left, handle_right):
    """Puts Bezier keys with ALIGNED handles at the given places on fc, replacing its keys in
    [frames[0] - 0.5, frames[-1] + 0.5] and keeping every key outside that range as it was.

    frames: F increasing floats (scene frames, not necessarily whole); values: F floats;
    handle_left, handle_right: F x 2 floats, (frame, value) of each key's handles. For the handles
    to stay where they are put when Blender re-aligns ALIGNED handles (fc.update(), editing), each
    key's two handles must be on one line through the key.
    """
    frames = np.asarray(frames, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    _check(frames, values, "replace_keys_bezier")
    handle_left = np.asarray(handle_left, dtype=np.float64)
    handle_right = np.asarray(handle_right, dtype=np.float64)
    if handle_left.shape != (len(frames), 2) or handle_right.shape != (len(frames), 2):
        raise ValueError("replace_keys_bezier: handle_left and handle_right must be F x 2 (frame, value)")
    replace_keys_bezier_many([fc], frames, values[None], handle_left[None], handle_right[None])
