"""Writing keys in bulk (addon/keys.py), checked with Blender's own F-curve evaluation."""

import bpy
import numpy as np
import pytest

import blender_util as U

ALL_PROPS = ("co", "handle_left", "handle_right", "interpolation", "handle_left_type", "handle_right_type",
             "easing", "type", "back", "amplitude", "period")


def fcurve(path="location", index=0):
    """A fresh F-curve on a new empty's action (the add-on's own action and slot handling)."""
    U.new_scene()
    obj = bpy.data.objects.new("Target", None)
    bpy.context.scene.collection.objects.link(obj)
    compat = U.addon("compat")
    action, slot = compat.ensure_action(obj, "TestAction")
    return compat.Channels(action, slot).ensure(path, index, "Target")


def read(fc):
    """{property: array} of every key of fc, plus its identifiers for the enums."""
    points = fc.keyframe_points
    n = len(points)
    out = {}
    for prop in ALL_PROPS:
        width = 2 if prop in ("co", "handle_left", "handle_right") else 1
        is_enum = prop in ("interpolation", "handle_left_type", "handle_right_type", "easing", "type")
        buf = np.empty(n * width, np.int32 if is_enum else np.float32)
        points.foreach_get(prop, buf)
        out[prop] = buf.reshape(n, width) if width == 2 else buf
    for prop in ("interpolation", "handle_left_type", "handle_right_type", "easing", "type"):
        out[prop + "_id"] = [getattr(k, prop) for k in points]
    return out


def evaluate(fc, xs):
    return np.array([fc.evaluate(float(x)) for x in xs])


def hermite(frames, values, slopes, x):
    """Cubic Hermite through (frames, values) with the given slopes, at x (computed here)."""
    i = np.clip(np.searchsorted(frames, x, side="right") - 1, 0, len(frames) - 2)
    h = frames[i + 1] - frames[i]
    s = (x - frames[i]) / h
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * values[i] + h10 * h * slopes[i] + h01 * values[i + 1] + h11 * h * slopes[i + 1]


def third_handles(frames, values, slopes):
    """ALIGNED handles at 1/3 of each neighbouring interval, along the slope."""
    gaps = np.diff(frames)
    left_gap = np.concatenate([[gaps[0]], gaps]) / 3.0
    right_gap = np.concatenate([gaps, [gaps[-1]]]) / 3.0
    left = np.column_stack([frames - left_gap, values - slopes * left_gap])
    right = np.column_stack([frames + right_gap, values + slopes * right_gap])
    return left, right


def bezier_case():
    frames = np.array([1.0, 3.5, 7.0, 8.0, 12.25, 20.0])
    values = np.array([0.2, -0.7, 0.4, 0.45, 1.3, -0.1])
    slopes = np.array([0.0, 0.3, 0.1, -0.2, 0.05, 0.4])
    return frames, values, slopes


def add_outside_keys(fc):
    """Keys before, inside and after the range 1..20, each with its own settings.
    Returns the frames of the keys that must survive."""
    points = fc.keyframe_points
    settings = [  # frame, value, interpolation, left type, right type, key type, easing
        (-10.0, 2.0, 'CONSTANT', 'FREE', 'FREE', 'BREAKDOWN', 'EASE_IN'),
        (-4.0, -1.0, 'BACK', 'ALIGNED', 'ALIGNED', 'EXTREME', 'EASE_OUT'),
        (5.0, 9.0, 'LINEAR', 'VECTOR', 'VECTOR', 'JITTER', 'AUTO'),     # inside: replaced
        (20.4, 9.0, 'LINEAR', 'VECTOR', 'VECTOR', 'JITTER', 'AUTO'),    # inside the half-frame margin
        (31.0, 0.5, 'BEZIER', 'FREE', 'ALIGNED', 'MOVING_HOLD', 'EASE_IN_OUT'),
        (45.0, 3.0, 'ELASTIC', 'AUTO', 'AUTO', 'KEYFRAME', 'EASE_IN'),
    ]
    for frame, value, interpolation, left, right, kind, easing in settings:
        key = points.insert(frame, value)
        key.interpolation, key.handle_left_type, key.handle_right_type = interpolation, left, right
        key.type, key.easing = kind, easing
        key.back, key.amplitude, key.period = 2.5, 0.7, 3.0
    by_frame = {round(k.co.x, 3): k for k in points}
    # Handles of their own: free ones anywhere, aligned ones on one line through the key.
    by_frame[-10.0].handle_left, by_frame[-10.0].handle_right = (-12.0, 5.0), (-9.0, -3.0)
    by_frame[-4.0].handle_left, by_frame[-4.0].handle_right = (-6.0, -2.0), (-3.0, -0.5)
    by_frame[31.0].handle_left, by_frame[31.0].handle_right = (29.0, 4.0), (33.0, 1.5)
    fc.update()
    return [-10.0, -4.0, 31.0, 45.0]


def kept(keys, frames):
    rows = np.isin(np.round(keys["co"][:, 0], 3), frames)
    return {p: (v[rows] if isinstance(v, np.ndarray) else [x for x, r in zip(v, rows) if r])
            for p, v in keys.items()}


def test_dense_keys_evaluate_to_the_values_in_blender():
    fc = fcurve()
    scene = bpy.context.scene
    scene.frame_set(7)
    frames = np.arange(1.0, 41.0)
    values = np.sin(frames * 0.37) * 3.0 + 0.01 * frames**2
    U.addon("keys").replace_keys(fc, frames, values)
    assert len(fc.keyframe_points) == len(frames)
    # The scene sees the new keys (keyframe_points.add tags the animation; no fc.update() needed).
    bpy.context.view_layer.update()
    assert abs(bpy.data.objects["Target"].location.x - values[6]) < 2e-6
    np.testing.assert_allclose(evaluate(fc, frames), values.astype(np.float32), rtol=0, atol=2e-6)
    # LINEAR between frames, whatever the handles are.
    half = frames[:-1] + 0.5
    np.testing.assert_allclose(evaluate(fc, half), 0.5 * (values[:-1] + values[1:]), rtol=0, atol=4e-6)
    keys = read(fc)
    assert set(keys["interpolation_id"]) == {'LINEAR'}
    assert set(keys["handle_left_type_id"]) == set(keys["handle_right_type_id"]) == {'AUTO_CLAMPED'}
    assert set(keys["type_id"]) == {'KEYFRAME'} and set(keys["easing_id"]) == {'AUTO'}
    # What Blender does when the keys are edited (handles recalculated) changes nothing of the curve,
    # and then the handles sit on each side of their key.
    xs = np.concatenate([frames, half, [-3.0, 50.0]])
    before = evaluate(fc, xs)
    fc.update()
    np.testing.assert_array_equal(evaluate(fc, xs), before)
    keys = read(fc)
    assert np.all(keys["handle_left"][:, 0] < frames) and np.all(keys["handle_right"][:, 0] > frames)


def test_written_keys_do_not_depend_on_the_user_preferences():
    edit = bpy.context.preferences.edit
    saved = edit.keyframe_new_interpolation_type, edit.keyframe_new_handle_type
    try:
        reference = []
        for interpolation, handles in [saved, ('CONSTANT', 'VECTOR'), ('ELASTIC', 'FREE')]:
            edit.keyframe_new_interpolation_type, edit.keyframe_new_handle_type = interpolation, handles
            fc = fcurve()
            frames, values, slopes = bezier_case()
            left, right = third_handles(frames, values, slopes)
            U.addon("keys").replace_keys_bezier(fc, frames, values, left, right)
            bezier = read(fc)
            fc = fcurve()
            U.addon("keys").replace_keys(fc, np.arange(1.0, 11.0), np.linspace(0.0, 1.0, 10))
            reference.append((bezier, read(fc)))
        assert set(reference[0][0]["interpolation_id"]) == {'BEZIER'}
        for bezier, dense in reference[1:]:
            for prop in ALL_PROPS:
                np.testing.assert_array_equal(bezier[prop], reference[0][0][prop], err_msg=prop)
                np.testing.assert_array_equal(dense[prop], reference[0][1][prop], err_msg=prop)
    finally:
        edit.keyframe_new_interpolation_type, edit.keyframe_new_handle_type = saved


def test_bezier_keys_with_third_handles_are_the_cubic_hermite_in_blender():
    fc = fcurve()
    frames, values, slopes = bezier_case()
    left, right = third_handles(frames, values, slopes)
    U.addon("keys").replace_keys_bezier(fc, frames, values, left, right)
    keys = read(fc)
    assert set(keys["interpolation_id"]) == {'BEZIER'}
    assert set(keys["handle_left_type_id"]) == set(keys["handle_right_type_id"]) == {'ALIGNED'}
    # The handles are where we put them (fc.update() inside did not move them).
    np.testing.assert_allclose(keys["handle_left"], left, rtol=0, atol=2e-6)
    np.testing.assert_allclose(keys["handle_right"], right, rtol=0, atol=2e-6)
    xs = np.concatenate([frames, np.arange(1.0, 20.0, 0.5)])
    np.testing.assert_allclose(evaluate(fc, xs), hermite(frames, values, slopes, xs), rtol=0, atol=1e-5)


@pytest.mark.parametrize("guess", [0, -3, 3], ids=["guessed-right", "guessed-short", "guessed-long"])
def test_bezier_keys_made_before_their_count_is_known_are_the_same_keys(guess):
    """keys.BezierKeys adds a guessed number of keys first (a sparse bake, while its key fit runs),
    then writes: whether the guess was right, short or long, every property of every key is what
    replace_keys_bezier writes, and a F-curve that had keys is written the usual way."""
    keys = U.addon("keys")
    frames, values, slopes = bezier_case()
    left, right = third_handles(frames, values, slopes)
    fc = fcurve()
    keys.replace_keys_bezier(fc, frames, values, left, right)
    expected = read(fc)
    fc.keyframe_points.clear()
    compat = U.addon("compat")  # a keyed F-curve on the same action: not given keys ahead
    anim = bpy.data.objects["Target"].animation_data
    kept = compat.Channels(anim.action, anim.action_slot if compat.SLOTTED else None).ensure("rotation_euler", 1, "Target")
    kept.keyframe_points.insert(-5.0, 2.0)
    made = []
    ahead = keys.BezierKeys([fc, kept], len(frames) + guess, made)
    assert len(fc.keyframe_points) == len(frames) + guess and len(kept.keyframe_points) == 1 and len(made) == 1
    ahead.write([fc, kept], frames, np.array([values, values]), np.array([left, left]), np.array([right, right]))
    got = read(fc)
    for prop in expected:
        np.testing.assert_array_equal(np.asarray(got[prop]), np.asarray(expected[prop]), err_msg=prop)
    assert len(kept.keyframe_points) == len(frames) + 1  # the key at -5, outside the range, is kept
    xs = np.arange(1.0, 20.0, 0.5)
    np.testing.assert_allclose(evaluate(fc, xs), hermite(frames, values, slopes, xs), rtol=0, atol=1e-5)


def test_update_does_not_move_aligned_handles():
    fc = fcurve()
    frames, values, slopes = bezier_case()
    left, right = third_handles(frames, values, slopes)
    U.addon("keys").replace_keys_bezier(fc, frames, values, left, right)
    before = read(fc)
    fc.update()
    after = read(fc)
    np.testing.assert_allclose(after["handle_left"], before["handle_left"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(after["handle_right"], before["handle_right"], rtol=0, atol=1e-6)
    assert after["handle_left_type_id"] == before["handle_left_type_id"]


@pytest.mark.parametrize("kind", ["dense", "bezier"])
def test_keys_outside_the_range_survive_and_a_second_write_is_identical(kind):
    fc = fcurve()
    survivors = add_outside_keys(fc)
    before = kept(read(fc), survivors)
    keys = U.addon("keys")
    if kind == "dense":
        frames = np.arange(1.0, 21.0)
        values = np.cos(frames * 0.3)
        write = lambda: keys.replace_keys(fc, frames, values)  # noqa: E731
    else:
        frames, values, slopes = bezier_case()
        left, right = third_handles(frames, values, slopes)
        write = lambda: keys.replace_keys_bezier(fc, frames, values, left, right)  # noqa: E731
    write()
    first = read(fc)
    np.testing.assert_array_equal(np.round(first["co"][:, 0], 3),
                                  np.sort(np.concatenate([survivors, frames]).astype(np.float32)).round(3))
    after = kept(first, survivors)
    for prop in ALL_PROPS + tuple(p + "_id" for p in ("interpolation", "handle_left_type", "handle_right_type",
                                                         "easing", "type")):
        if prop in ("handle_left", "handle_right"):
            continue
        np.testing.assert_array_equal(np.asarray(after[prop]), np.asarray(before[prop]), err_msg=prop)
    # Free and aligned handles of their own stay where they were; automatic ones follow their neighbours.
    own = [i for i, t in enumerate(before["handle_left_type_id"]) if t in ('FREE', 'ALIGNED')]
    np.testing.assert_allclose(after["handle_left"][own], before["handle_left"][own], rtol=0, atol=1e-6)
    own = [i for i, t in enumerate(before["handle_right_type_id"]) if t in ('FREE', 'ALIGNED')]
    np.testing.assert_allclose(after["handle_right"][own], before["handle_right"][own], rtol=0, atol=1e-6)
    # The new keys evaluate as written.
    np.testing.assert_allclose(evaluate(fc, frames), values.astype(np.float32), rtol=0, atol=2e-6)
    write()
    second = read(fc)
    for prop in first:
        np.testing.assert_array_equal(np.asarray(second[prop]), np.asarray(first[prop]), err_msg=prop)


def test_bad_frames_raise_before_writing():
    fc = fcurve()
    fc.keyframe_points.insert(3.0, 1.0)
    keys = U.addon("keys")
    with pytest.raises(ValueError, match="increase"):
        keys.replace_keys(fc, [1.0, 3.0, 2.0], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="same"):
        keys.replace_keys(fc, [1.0, 2.0], [0.0])
    with pytest.raises(ValueError, match="F x 2"):
        keys.replace_keys_bezier(fc, [1.0, 2.0], [0.0, 1.0], np.zeros((2, 3)), np.zeros((2, 2)))
    assert len(fc.keyframe_points) == 1 and fc.keyframe_points[0].co.x == 3.0
