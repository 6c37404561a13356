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


# --- A re-bake over keys already there (Live's case: the same frames) ---------------------------

SELECT_PROPS = ("select_control_point", "select_left_handle", "select_right_handle")


def every_property(fc):
    """read(fc) and the keys' selection: every property of every key, as a fresh bake leaves it."""
    out = read(fc)
    n = len(fc.keyframe_points)
    for prop in SELECT_PROPS:
        buf = np.empty(n, bool)
        fc.keyframe_points.foreach_get(prop, buf)
        out[prop] = buf
    return out


def assert_same_keys(got, expected):
    assert sorted(got) == sorted(expected)
    for prop in expected:
        np.testing.assert_array_equal(np.asarray(got[prop]), np.asarray(expected[prop]), err_msg=prop)


def edit_like_a_user(fc, frames=None):
    """Edits some of fc's keys as an animator would in the Graph Editor: an interpolation, handle
    types, a handle moved, a key's type and easing, its Back/Elastic settings, the selection.
    frames: only the keys on those frames (None: a few spread over the curve)."""
    points = fc.keyframe_points
    n = len(points)
    picked = [k for k in range(n) if frames is None and k % 3 == 1
              or frames is not None and round(points[k].co.x, 3) in frames]
    assert picked
    for j, k in enumerate(picked):
        key = points[k]
        if j % 4 == 0:
            key.interpolation = 'BEZIER'
            key.handle_left_type, key.handle_right_type = 'FREE', 'VECTOR'
            key.handle_left = (key.co.x - 0.7, key.co.y + 2.0)
        elif j % 4 == 1:
            key.interpolation, key.easing = 'ELASTIC', 'EASE_OUT'
            key.back, key.amplitude, key.period = 1.5, 0.25, 4.0
        elif j % 4 == 2:
            key.type = 'BREAKDOWN'
            key.handle_right_type = 'ALIGNED'
            key.handle_right = (key.co.x + 0.4, key.co.y - 1.0)
        else:
            key.interpolation = 'CONSTANT'
            key.type = 'JITTER'
        key.select_control_point = j % 2 == 0
        key.select_left_handle = False
        key.select_right_handle = j % 3 == 0
    return picked


@pytest.mark.parametrize("kind", ["dense", "bezier"])
def test_keys_written_again_on_the_same_frames_are_fresh_keys_whatever_was_edited(kind):
    """keys.py's re-bake (the keys replaced on the frames they are on) over keys the user edited:
    every property of every key is what a write into an F-curve with no keys gives, bit for bit."""
    keys = U.addon("keys")
    if kind == "dense":
        frames = np.arange(1.0, 41.0)

        def write(fc, values):
            keys.replace_keys(fc, frames, values)
        first, second = np.sin(frames * 0.2), np.cos(frames * 0.3) + 0.01 * frames
    else:
        frames, values, slopes = bezier_case()

        def write(fc, v):
            left, right = third_handles(frames, v, slopes)
            keys.replace_keys_bezier(fc, frames, v, left, right)
        first, second = values, values[::-1] * 0.5 + 0.1
    fc = fcurve()
    write(fc, second)
    fresh = every_property(fc)
    fc = fcurve()
    write(fc, first)
    edit_like_a_user(fc)
    edited = every_property(fc)
    assert not all(np.array_equal(np.asarray(edited[p]), np.asarray(fresh[p])) for p in SELECT_PROPS)
    write(fc, second)
    assert_same_keys(every_property(fc), fresh)
    np.testing.assert_allclose(evaluate(fc, frames), second.astype(np.float32), rtol=0, atol=2e-6)


def test_keys_written_again_on_other_frames_replace_those_in_the_range_and_keep_the_others():
    """The same count of keys moved by a few frames, then more keys, then fewer: the keys in the
    range written (and its half-frame margin) are replaced by fresh ones, those outside it are kept
    with everything the user set on them, whichever keys bound the curve."""
    keys = U.addon("keys")
    fc = fcurve()
    keys.replace_keys(fc, np.arange(1.0, 21.0), np.zeros(20))
    edit_like_a_user(fc, frames={1.0, 2.0, 3.0, 10.0})
    before = every_property(fc)
    kept_before = kept(before, [1.0, 2.0, 3.0])
    frames = np.arange(3.6, 23.6)  # 20 keys again, the first three old ones before the range
    values = np.linspace(-1.0, 1.0, 20)
    keys.replace_keys(fc, frames, values)
    after = every_property(fc)
    np.testing.assert_array_equal(after["co"][:, 0], np.concatenate([[1.0, 2.0, 3.0], frames]).astype(np.float32))
    for prop in kept_before:
        if prop not in ("handle_left", "handle_right"):  # (automatic handles follow their new neighbours)
            np.testing.assert_array_equal(np.asarray(kept(after, [1.0, 2.0, 3.0])[prop]), np.asarray(kept_before[prop]),
                                          err_msg=prop)
    assert set(after["interpolation_id"][3:]) == {'LINEAR'} and set(after["type_id"][3:]) == {'KEYFRAME'}
    assert after["select_control_point"][3:].all() and after["select_left_handle"][3:].all()
    np.testing.assert_allclose(evaluate(fc, frames), values.astype(np.float32), rtol=0, atol=2e-6)
    # More keys over a range holding all of them, then fewer: every old key replaced.
    for frames in (np.arange(0.5, 41.0), np.arange(1.0, 11.0)):
        fc = fcurve()
        keys.replace_keys(fc, np.arange(1.0, 21.0) if len(frames) > 20 else np.arange(1.0, 11.0, 0.5), np.ones(20))
        edit_like_a_user(fc)
        keys.replace_keys(fc, frames, np.sin(frames))
        got = every_property(fc)
        fresh_fc = fcurve()
        keys.replace_keys(fresh_fc, frames, np.sin(frames))
        assert_same_keys(got, every_property(fresh_fc))
    # The half-frame margin, at its bounds: a key at exactly first - 0.5 is replaced, one just
    # before it kept (whether the curve's own first key or not).
    fc = fcurve()
    points = fc.keyframe_points
    for frame in (0.49, 0.5, 7.0, 20.5):
        points.insert(frame, 3.0)
    keys.replace_keys(fc, np.arange(1.0, 21.0), np.zeros(20))
    np.testing.assert_array_equal(read(fc)["co"][:, 0], np.concatenate([[0.49], np.arange(1.0, 21.0)]).astype(np.float32))


def chain_scene():
    """A 4-bone chain (Rig), an arc drawn with pen timing (Stroke) and an orthographic camera."""
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = 1, 40
    U.add_camera(orthographic=True)
    y = np.linspace(-6.0, 6.0, 41)
    U.add_stroke("Stroke", np.column_stack([np.zeros(41), y, 2.0 - 0.04 * y ** 2]), delta_time=np.linspace(0.0, 1.6, 41))
    return U.add_chain("Rig", [(0, 0, 0), (0, 0.4, 0), (0, 0.8, 0), (0, 1.2, 0), (0, 1.6, 0)])


def motion_fcurves(arm):
    anim = arm.animation_data
    compat = U.addon("compat")
    return list(compat.Channels(anim.action, anim.action_slot if compat.SLOTTED else None).all())


def motion_keys(arm):
    """{(data_path, index): every property of its keys} of the armature's action, and all_keys'."""
    return {(fc.data_path, fc.array_index): every_property(fc) for fc in motion_fcurves(arm)}, U.all_keys(arm)


@pytest.mark.parametrize("keys_kind", ["dense", "sparse"])
def test_a_rebake_over_keys_the_user_edited_gives_the_keys_of_a_fresh_bake(keys_kind):
    """A motion baked, its keys edited in the Graph Editor's ways (interpolation, handle types, a
    handle moved, a key's type and easing, the selection), then baked again from the same strokes
    (the Live path: live.rebake_live) or by operations.rebake: its keys are those of a bake into
    an action with no keys, every property of every key, bit for bit."""
    arm = chain_scene()
    operations = U.addon("operations")
    extra = {"keys": "sparse"} if keys_kind == "sparse" else {}
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3", frames=(1, 40), motion="m", **extra)
    bpy.data.actions.remove(arm.animation_data.action)
    operations.rebake(bpy.context, arm, "m")  # the fresh bake: into a new action
    fresh, fresh_all = motion_keys(arm)
    assert len(fresh) >= 4 * 7 and all(len(k["co"]) for k in fresh.values())
    for rebake in ("operations", "live"):
        for fc in motion_fcurves(arm)[::2]:
            edit_like_a_user(fc)
        edited, _ = motion_keys(arm)
        assert any(not np.array_equal(edited[c]["interpolation"], fresh[c]["interpolation"]) for c in fresh)
        if rebake == "operations":
            operations.rebake(bpy.context, arm, "m")
        else:
            arm.spacetime_sketch.motions["m"].live = True
            bpy.context.view_layer.objects.active = bpy.data.objects["Stroke"]
            assert U.addon("live").rebake_live(bpy.context, "Stroke", "Lines", print) == [("Rig", "m")]
        got, got_all = motion_keys(arm)
        assert sorted(got) == sorted(fresh)
        for channel in fresh:
            assert_same_keys(got[channel], fresh[channel])
            np.testing.assert_array_equal(got_all[channel], fresh_all[channel], err_msg=str(channel))


def test_a_rebake_over_other_frames_gives_the_keys_of_a_fresh_bake_there():
    """A motion's range changed (longer, then shorter and later): the re-bake over its old keys
    gives a fresh bake's keys on the new frames, and keys of the old range outside the new one stay."""
    arm = chain_scene()
    operations = U.addon("operations")
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3", frames=(5, 30), motion="m")
    for fc in motion_fcurves(arm):
        edit_like_a_user(fc)
    operations.set_settings(bpy.context, arm, "m", frames=(1, 40))  # every old key in the range
    got, got_all = motion_keys(arm)
    bpy.data.actions.remove(arm.animation_data.action)
    operations.rebake(bpy.context, arm, "m")
    fresh, fresh_all = motion_keys(arm)
    for channel in fresh:
        assert_same_keys(got[channel], fresh[channel])
        np.testing.assert_array_equal(got_all[channel], fresh_all[channel], err_msg=str(channel))
    # Later and shorter: the keys on frames 1..10 stay as they were (the last bake's), those of
    # 11..40 are a fresh bake's of that range (all but their automatic handles, which Blender
    # places anew around the kept keys).
    operations.set_settings(bpy.context, arm, "m", frames=(11, 40))
    got, _ = motion_keys(arm)
    bpy.data.actions.remove(arm.animation_data.action)
    operations.rebake(bpy.context, arm, "m")
    later, _ = motion_keys(arm)
    before = list(np.arange(1.0, 11.0))
    for channel in fresh:
        keys = got[channel]
        np.testing.assert_array_equal(keys["co"][:, 0], np.arange(1.0, 41.0).astype(np.float32))
        old, new = kept(keys, before), kept(keys, list(np.arange(11.0, 41.0)))
        for prop in later[channel]:
            if prop not in ("handle_left", "handle_right"):
                np.testing.assert_array_equal(np.asarray(old[prop]), np.asarray(kept(fresh[channel], before)[prop]),
                                              err_msg=prop)
                np.testing.assert_array_equal(np.asarray(new[prop]), np.asarray(later[channel][prop]), err_msg=prop)
