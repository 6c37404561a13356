"""Over-sketching a baked motion (issue 10, points 4 to 6 and 8), in real Blender through the
installed extension, measured on Blender's own evaluation of the baked rig (sketch_util).

Keys are drawn over the body on Grease Pencil layers and registered with operations.add_key (the
command line's add-key), or drawn on the motion's over-sketch layer and picked up by the next bake
(the panel's Over-sketch Key, then Bake).
"""

import os

import bpy
import numpy as np
import pytest

import blender_util as U
from sketch_util import (FIRST, LAST, MOTION, add_key, arc, arc_fractions, assert_on_stroke, assert_same_keys,
                         build, distance_to_polyline, draw, frames_differing, hump, joints_px, key_lines, keys_at,
                         motion_px, near_curve_key, off_stroke, ops, stored_keys)


# --- Point 4: a key at its time, end to end ---------------------------------------------------------

@pytest.mark.parametrize("reversed_, camera, keys", [
    (False, "orthographic", "every-frame"),
    (True, "orthographic", "every-frame"),
    (False, "moving", "every-frame"),
    (True, "perspective", "sparse"),
], ids=["drawn-from-the-root", "drawn-from-the-tip", "moving-camera", "perspective-sparse-keys"])
def test_at_its_frame_the_body_lies_on_the_key_end_to_end(reversed_, camera, keys):
    scene, cam, arm, _ = build(camera=camera, keys=keys)
    key = hump()
    drawn = key[::-1] if reversed_ else key
    base_near, _ = off_stroke(scene, cam, arm, 21, key)
    assert base_near > 0.05  # the motion underneath is elsewhere
    # (Drawn on an object of its own, moved: its points are where the camera sees them.)
    summary = add_key(arm, 21, drawn, location=(0.0, 0.5, -0.3) if camera == "moving" else None)
    (resolved,) = summary.sketched_keys
    assert resolved["frame"] == 21 and resolved["reversed"] == reversed_
    # Matched as the motion runs: the root at the end of the key nearer to where the root was.
    assert_on_stroke(scene, cam, arm, 21, key)
    assert off_stroke(scene, cam, arm, 20, key)[0] > 1e-3  # a key, not a hold


def test_deleting_a_keys_keyframe_removes_the_key():
    scene, cam, arm, _ = build()
    without = U.all_keys(arm)
    add_key(arm, 21, hump(), relative=True)
    assert frames_differing(U.all_keys(arm), without)
    bpy.data.objects["Sketch"].data.layers["Over"].frames.remove(21)
    summary = ops().rebake(bpy.context, arm, MOTION)
    assert any("dropped the settings of the key at frame 21 of layer 'Over'" in note for note in summary.notes)
    assert not summary.sketched_keys and stored_keys(arm) == []
    assert_same_keys(U.all_keys(arm), without)


@pytest.mark.parametrize("frames", [None, (8, 44)], ids=["scene-range", "own-range"])
def test_outside_its_interval_the_keys_are_the_bake_without_it_bit_for_bit(frames):
    own = {"frames": frames} if frames else {}  # (else the scene's range)
    scene, cam, arm, _ = build(scene_frames=(FIRST, 50) if frames else (FIRST, LAST), **own)
    first, last = frames or (FIRST, LAST)
    without = U.all_keys(arm)
    summary = add_key(arm, 21, hump(), interval=(13, 30))
    (resolved,) = summary.sketched_keys
    assert tuple(resolved["interval"]) == (13, 30)
    with_key = U.all_keys(arm)
    outside = [f for f in range(first, last + 1) if not 13 < f < 30]
    assert_same_keys(keys_at(with_key, outside), keys_at(without, outside))
    assert frames_differing(with_key, without) == set(range(14, 30))  # every frame inside differs
    assert_on_stroke(scene, cam, arm, 21, hump())


def deviation(a, b):
    """Per frame, the largest distance between two motions' joints (F x J x 2 each)."""
    return np.linalg.norm(a - b, axis=2).max(axis=1)


def second_differences(m):
    """Per inner frame, the largest |x(f + 1) - 2 x(f) + x(f - 1)| over the joints (F x J x 2)."""
    return np.linalg.norm(m[2:] - 2 * m[1:-1] + m[:-2], axis=2).max(axis=1)


def smooth_at(dev, f, side):
    """Whether a deviation from a motion that is C1 at frame index f grows from there as a C1 blend
    does: quadratically (the smoothstep's 3 x^2: the second frame away about 3.7 times the first for
    10 frames), not linearly as at a kink (2 times)."""
    d1, d2 = dev[f + side], dev[f + 2 * side]
    return d1 > 0 and d2 / d1 > 3.0


def test_blend_is_c1_at_both_ends_of_its_interval_and_at_the_key():
    frames = range(FIRST, LAST + 1)
    scene, cam, arm, _ = build()
    base = motion_px(scene, cam, arm, frames)
    t_a, t_k, t_b = 11, 21, 31
    add_key(arm, t_k, hump(), interval=(t_a, t_b))
    keyed = motion_px(scene, cam, arm, frames)
    at = {f: f - FIRST for f in (t_a, t_k, t_b)}
    dev = deviation(keyed, base)
    assert dev[:at[t_a] + 1].max() == 0.0 and dev[at[t_b]:].max() == 0.0  # the motion underneath, as it was
    # Inside, away from the motion underneath: it leaves with the same velocity (C1 at t_a) and
    # comes back to it with the same velocity (C1 at t_b)...
    assert smooth_at(dev, at[t_a], +1) and smooth_at(dev, at[t_b], -1), dev
    # ... and around the key, the body slows into it and out of it (C1 at t_k: still at its peak).
    from_key = np.linalg.norm(keyed - keyed[at[t_k]], axis=2).max(axis=1)
    assert smooth_at(from_key, at[t_k], -1) and smooth_at(from_key, at[t_k], +1), from_key
    # No kink anywhere: the second differences stay within the motion's own plus a smoothstep's
    # (6 D / N^2 for a change D over N frames, twice for the blend in polar form).
    bound = second_differences(base) + 12.0 * dev.max() / (t_k - t_a) ** 2
    assert (second_differences(keyed) <= bound).all()
    # The checks can fail: a key blending in and out over one frame each side is a kink at the
    # frames' scale, and it breaks both.
    ops().edit_layer(bpy.context, arm, MOTION, "Over", remove=True)
    add_key(arm, t_k, hump(), interval=(t_k - 1, t_k + 1))
    kinked = motion_px(scene, cam, arm, frames)
    assert not (second_differences(kinked) <= bound).all()
    kinked_dev = deviation(kinked, base)
    assert not smooth_at(kinked_dev, at[t_k] - 1, +1)


def test_default_intervals_reach_the_neighbouring_keys_or_the_key_span():
    scene, cam, arm, _ = build(key_span=8.0)
    without = U.all_keys(arm)
    draw("Sketch", "Over", 15, hump(y0=-4.0, y1=0.2, z=1.0))
    summary = add_key(arm, 28, hump(y0=0.0, y1=4.2, z=1.0))
    by_frame = {k["frame"]: tuple(k["interval"]) for k in summary.sketched_keys}
    # 15: none before, the key span (8); after, up to the key at 28. 28: back to 15, then the span.
    assert by_frame == {15: (7, 28), 28: (15, 36)}, by_frame
    outside = [f for f in range(FIRST, LAST + 1) if not 7 < f < 36]
    with_keys = U.all_keys(arm)
    assert_same_keys(keys_at(with_keys, outside), keys_at(without, outside))
    assert frames_differing(with_keys, without) == set(range(8, 36))


def test_a_keys_interval_and_time_edited_as_the_panel_does_apply_at_the_next_bake():
    scene, cam, arm, _ = build(key_span=8.0)
    without = U.all_keys(arm)
    stroke = hump(y0=2.0, y1=6.0, z=1.0, height=0.8)  # over the arc's right part, about y = 4
    add_key(arm, 21, stroke)
    item = arm.spacetime_sketch.motions[MOTION]
    key = item.layers["Over"].keys[0]  # the fields of the panel's Keys list, as it edits them
    key.use_interval, key.before, key.after = True, 3.0, 5.0
    bpy.context.view_layer.objects.active = arm
    assert bpy.ops.spacetime_sketch.bake() == {'FINISHED'}  # the panel's Bake: the active motion
    (resolved,) = stored_keys(arm)
    assert (resolved.before, resolved.after) == (3.0, 5.0)
    keys = U.all_keys(arm)
    assert frames_differing(keys, without) == set(range(19, 26))  # (18, 26): the open interval
    assert_on_stroke(scene, cam, arm, 21, stroke)
    key.time = 'curve'  # its time from the curve's point nearest to the stroke
    assert bpy.ops.spacetime_sketch.bake() == {'FINISHED'}
    moved = ops().rebake(bpy.context, arm, MOTION).sketched_keys[0]["frame"]
    assert moved > 26 and frames_differing(U.all_keys(arm), keys)  # (the arc's y = 4: about frame 32)
    assert_on_stroke(scene, cam, arm, moved, stroke, tolerance=1e-2)


def test_on_key_lines_a_key_between_them_blends_up_to_them():
    scene, cam, arm, _ = build("keys")
    without = U.all_keys(arm)
    summary = add_key(arm, 11, hump(y0=-4, y1=0.2, z=-1.0))
    (resolved,) = summary.sketched_keys
    assert tuple(resolved["interval"]) == (1, 21) and not resolved["replaces_key_line"]
    assert_on_stroke(scene, cam, arm, 11, hump(y0=-4, y1=0.2, z=-1.0))
    outside = range(21, LAST + 1)
    assert_same_keys(keys_at(U.all_keys(arm), outside), keys_at(without, outside))


def test_on_key_lines_a_key_at_a_key_lines_frame_replaces_it():
    scene, cam, arm, _ = build("keys")
    key = hump(y0=-2.5, y1=1.7, z=0.5)
    # The same motion with that key line redrawn as the key, baked from another object...
    for frame, line in zip((1, 21, 41), key_lines()):
        draw("Redrawn", "Lines", frame, key if frame == 21 else line)
    U.bake(stroke="Redrawn", armature="Rig", from_bone="b0", to_bone="b3", lines="keys", motion="redrawn")
    redrawn = U.all_keys(arm)
    ops().remove_motion(arm, "redrawn")
    # ... and the key over-sketched at frame 21 of the first.
    summary = add_key(arm, 21, key[::-1])  # from the other end: matched as the key line would be
    (resolved,) = summary.sketched_keys
    assert resolved["replaces_key_line"]
    assert_same_keys(U.all_keys(arm), redrawn)
    assert_on_stroke(scene, cam, arm, 21, key)


def nearest_parameter(polyline, point):
    """Where along a polyline (its point index, fractional) it comes nearest to a point."""
    a, ab = polyline[:-1], np.diff(polyline, axis=0)
    x = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    k = int(np.argmin(np.linalg.norm(a + x[:, None] * ab - point, axis=1)))
    return k + x[k]


def test_a_key_timed_by_the_curve_is_where_the_body_passes_its_nearest_point():
    frames = range(FIRST, LAST + 1)
    scene, cam, arm, _ = build()
    base = motion_px(scene, cam, arm, frames)
    key = near_curve_key()  # drawn at frame 5
    summary = add_key(arm, 5, key, time="curve", interval=(-5, 15))
    (resolved,) = summary.sketched_keys
    # Measured: the arc's point nearest to the key, and the frame where the body's middle (half its
    # length along) passes it, in the motion underneath.
    curve_px = U.to_pixels(scene, cam, arc())
    dense = U.polyline_at(curve_px, arc_fractions(curve_px)[0], np.linspace(0.0, 1.0, 4001))
    nearest = dense[np.argmin(distance_to_polyline(dense, U.to_pixels(scene, cam, key)))]
    middles = np.array([U.polyline_at(j, arc_fractions(j)[0], np.array([0.5]))[0] for j in base])
    passes = FIRST + nearest_parameter(middles, nearest)  # a fractional frame
    assert passes > 20 and abs(resolved["frame"] - passes) <= 0.5, (resolved, passes)
    # Its own interval, 10 frames each side, around that time.
    assert np.allclose(resolved["interval"], (resolved["frame"] - 10, resolved["frame"] + 10), atol=0.11)
    # There the body lies on the key (at the frame nearest to its time: within what half a frame
    # of a 10-frame blend leaves, 3 (0.5 / 10)^2 of the way back).
    frame = int(round(resolved["frame"]))
    near, matched = off_stroke(scene, cam, arm, frame, key)
    assert near < 0.01 and matched < 0.01, (near, matched)
    assert off_stroke(scene, cam, arm, 5, key)[0] > 0.1  # not at the frame it was drawn on


def test_a_key_drawn_on_the_bases_own_layer_is_refused():
    """It would read the base's stroke as a key too, and turn the base into key lines."""
    scene, cam, arm, _ = build()
    baked = U.all_keys(arm)
    draw("Stroke", "Lines", 21, hump())
    with pytest.raises(U.addon("errors").BakeError) as info:
        ops().add_key(bpy.context, arm, MOTION, "Stroke", "Lines", 21)
    assert "layer 'Lines' of motion 'b0-b3' reads the Grease Pencil layer 'Lines' of 'Stroke', as the motion's " \
           "base does" in str(info.value)
    assert [x.name for x in U.addon("store").read_motion(arm, MOTION).layers] == ["Base"]
    assert_same_keys(U.all_keys(arm), baked)


def test_two_keys_timed_by_the_curve_at_one_time_are_refused_by_name():
    scene, cam, arm, _ = build()
    add_key(arm, 5, near_curve_key(), time="curve")
    baked, stored = U.all_keys(arm), stored_keys(arm)
    draw("Sketch", "Over", 9, near_curve_key())
    with pytest.raises(U.addon("errors").BakeError) as info:
        ops().add_key(bpy.context, arm, MOTION, "Sketch", "Over", 9, time="curve")
    assert "the keys at frames 5 and 9 of layer 'Over' of motion 'b0-b3' are at one time" in str(info.value)
    assert stored_keys(arm) == stored  # nothing changed
    assert_same_keys(U.all_keys(arm), baked)


# --- Sliding a key's Grease Pencil keyframe -------------------------------------------------------------

def test_sliding_the_keyframe_moves_the_pose_and_the_key_keeps_its_settings():
    frames = list(range(FIRST, LAST + 1))
    scene, cam, arm, _ = build("still")  # one key line: the body stands still underneath
    summary = add_key(arm, 15, hump(y0=-2, y1=2.2, z=0.0), interval=(11, 22), relative=True)
    assert tuple(summary.sketched_keys[0]["interval"]) == (11, 22)
    (before,) = stored_keys(arm)
    old = motion_px(scene, cam, arm, frames)
    n = 5
    layer = bpy.data.objects["Sketch"].data.layers["Over"]
    layer.frames.move(15, 15 + n)  # the Dope Sheet's slide
    summary = ops().rebake(bpy.context, arm, MOTION)
    (resolved,) = summary.sketched_keys
    assert resolved["frame"] == 20 and tuple(resolved["interval"]) == (16, 27)
    (after,) = stored_keys(arm)
    assert (after.frame, after.before, after.after, after.relative) == (20, 4.0, 7.0, True)
    assert after.reference == before.reference  # taken at its first bake, kept
    new = motion_px(scene, cam, arm, frames)
    length = arc_fractions(old[14])[1]
    # The pose at f + n is the old pose at f, everywhere (the interval moved with the key).
    np.testing.assert_allclose(new[n:], old[:-n], atol=1e-5 * length, rtol=0)
    assert np.abs(new[14] - old[14]).max() > 0.05 * length  # it did move


def test_a_live_motion_follows_its_keyframe_slid_in_the_dope_sheet():
    # (issue 14 point 1: Slide Keyframes (Live) is the Dope Sheet's G then this Live Re-bake; the
    # GUI test gui_test_live_edits.py presses G there)
    frames = list(range(FIRST, LAST + 1))
    scene, cam, arm, _ = build("still")
    add_key(arm, 15, hump(y0=-2, y1=2.2, z=0.0), interval=(11, 22))
    arm.spacetime_sketch.motions[MOTION].live = True
    old = motion_px(scene, cam, arm, frames)
    sketch = bpy.data.objects["Sketch"]
    for obj in bpy.data.objects:  # (only the slid keyframe selected, as the Dope Sheet leaves it)
        if obj.type == 'GREASEPENCIL':
            for layer in obj.data.layers:
                for f in layer.frames:
                    f.select = False
    layer = sketch.data.layers["Over"]
    layer.frames.move(15, 20)
    next(f for f in layer.frames if f.frame_number == 20).select = True
    assert bpy.ops.spacetime_sketch.live_bake(scope='KEYFRAMES') == {'FINISHED'}
    new = motion_px(scene, cam, arm, frames)
    length = arc_fractions(old[14])[1]
    np.testing.assert_allclose(new[5:], old[:-5], atol=1e-5 * length, rtol=0)  # the pose moved by 5 frames
    # Nothing selected on the motion's layers: nothing baked (the keys stay, even if stale).
    layer.frames.move(20, 25)
    for f in layer.frames:
        f.select = False
    assert bpy.ops.spacetime_sketch.live_bake(scope='KEYFRAMES') == {'FINISHED'}
    np.testing.assert_allclose(motion_px(scene, cam, arm, frames), new, atol=1e-9, rtol=0)


def test_sliding_a_key_on_a_moving_motion_moves_its_interval():
    scene, cam, arm, _ = build()
    without = U.all_keys(arm)
    key = hump()
    add_key(arm, 21, key, interval=(15, 27))
    bpy.data.objects["Sketch"].data.layers["Over"].frames.move(21, 18)
    summary = ops().rebake(bpy.context, arm, MOTION)
    assert tuple(summary.sketched_keys[0]["interval"]) == (12, 24)
    assert_on_stroke(scene, cam, arm, 18, key)
    with_key = U.all_keys(arm)
    assert frames_differing(with_key, without) == set(range(13, 24))


# --- Point 5: absolute and relative keys -----------------------------------------------------------------

def polar(joints):
    d = np.diff(joints, axis=0)
    return np.unwrap(np.arctan2(d[:, 1], d[:, 0])), np.linalg.norm(d, axis=1), joints[0]


def difference(keyed, base):
    """A line's polar difference from another (joints in pixels): segment angles, length ratios, root."""
    (a1, l1, r1), (a0, l0, r0) = polar(keyed), polar(base)
    return a1 - a0, l1 / l0, r1 - r0


@pytest.mark.parametrize("relative", [True, False], ids=["relative", "absolute"])
def test_a_relative_key_rides_on_a_redrawn_base_an_absolute_one_stays(relative):
    scene, cam, arm, _ = build()
    t_k = 21
    key = hump()
    base_old = joints_px(scene, cam, arm, t_k)
    add_key(arm, t_k, key, relative=relative)
    assert_on_stroke(scene, cam, arm, t_k, key)  # drawn over the motion it was made on: it is the key
    keyed_old = joints_px(scene, cam, arm, t_k)
    # The base redrawn higher and bent more; baked again, then without the key for the new motion
    # underneath.
    draw("Stroke", "Lines", 1, arc(top=4.5, bend=0.14))
    ops().rebake(bpy.context, arm, MOTION)
    keyed_new = joints_px(scene, cam, arm, t_k)
    ops().edit_layer(bpy.context, arm, MOTION, "Over", mute=True)
    base_new = joints_px(scene, cam, arm, t_k)
    length = arc_fractions(keyed_old)[1]
    assert np.linalg.norm(base_new - base_old, axis=1).max() > 0.2 * length  # the base did change
    old, new = difference(keyed_old, base_old), difference(keyed_new, base_new)
    if relative:
        # The edit rides on the new motion: the same difference from the line underneath.
        np.testing.assert_allclose(new[0], old[0], atol=1e-4)
        np.testing.assert_allclose(new[1], old[1], rtol=1e-4)
        np.testing.assert_allclose(new[2], old[2], atol=1e-4 * length)
        assert np.linalg.norm(keyed_new - keyed_old, axis=1).max() > 0.1 * length
    else:
        # It replaces the motion there: the body stays on the key.
        np.testing.assert_allclose(keyed_new, keyed_old, atol=1e-4 * length, rtol=0)
        # So its difference from the line underneath is not what it was.
        assert np.linalg.norm(new[2] - old[2]) > 0.1 * length and np.abs(new[0] - old[0]).max() > 0.02


@pytest.mark.parametrize("case", ["on-a-curve", "after-a-key-still-blending", "timed-by-the-curve",
                                  "on-bent-key-lines"])
def test_a_relative_key_is_drawn_where_it_is_made(case):
    """Its reference is the line it was drawn over: the layers below, and the keys of its own layer
    before it, at its time, where the body is when it is made (kept where the bake asks the line:
    at the joints)."""
    scene, cam, arm, _ = build("bent keys" if case == "on-bent-key-lines" else "curve")
    key, frame = hump(y0=-1.0, y1=3.2, z=3.5 if case != "on-bent-key-lines" else 1.5, height=-1.0), 25
    if case == "after-a-key-still-blending":
        draw("Sketch", "Over", 15, hump(y0=-4.0, y1=0.2, z=1.0))
        ops().add_key(bpy.context, arm, MOTION, "Sketch", "Over", 15, interval=(5, 35))
    summary = add_key(arm, 5 if case == "timed-by-the-curve" else frame,
                      near_curve_key() if case == "timed-by-the-curve" else key, relative=True,
                      time="curve" if case == "timed-by-the-curve" else "frame")
    tolerance = 1e-3
    if case == "timed-by-the-curve":
        # At its time from the curve, as reported (to a tenth of a frame): within what the body
        # underneath moves in a twentieth of a frame, and the keys' interpolation between frames.
        key, frame, tolerance = near_curve_key(), summary.sketched_keys[0]["frame"], 1e-2
        assert frame > 20
    assert_on_stroke(scene, cam, arm, frame, key, tolerance=tolerance)
    ops().rebake(bpy.context, arm, MOTION)  # the reference kept: the same
    assert_on_stroke(scene, cam, arm, frame, key, tolerance=tolerance)


def test_a_key_made_absolute_then_relative_again_takes_a_new_reference():
    scene, cam, arm, _ = build()
    key = hump()
    add_key(arm, 21, key, relative=True)
    assert stored_keys(arm)[0].reference is not None
    stored = arm.spacetime_sketch.motions[MOTION].layers["Over"].keys[0]  # as the panel edits it
    stored.relative = False
    ops().rebake(bpy.context, arm, MOTION)
    assert stored_keys(arm)[0].reference is None
    draw("Stroke", "Lines", 1, arc(top=4.5, bend=0.14))  # the base redrawn meanwhile
    ops().rebake(bpy.context, arm, MOTION)
    stored.relative = True
    summary = ops().rebake(bpy.context, arm, MOTION)
    assert any("took the reference of the relative key at frame 21" in note for note in summary.notes)
    assert_on_stroke(scene, cam, arm, 21, key)  # drawn over the motion as it is now


# --- Point 6: layers -------------------------------------------------------------------------------------

def test_mute_and_remove_restore_the_keys_without_the_layer_bit_for_bit():
    scene, cam, arm, _ = build()
    without = U.all_keys(arm)
    add_key(arm, 21, hump(), relative=True)
    with_layer = U.all_keys(arm)
    assert frames_differing(with_layer, without)
    ops().edit_layer(bpy.context, arm, MOTION, "Over", mute=True)
    assert_same_keys(U.all_keys(arm), without)
    ops().edit_layer(bpy.context, arm, MOTION, "Over", mute=False)
    assert_same_keys(U.all_keys(arm), with_layer)
    ops().edit_layer(bpy.context, arm, MOTION, "Over", remove=True)
    assert_same_keys(U.all_keys(arm), without)
    assert [layer.name for layer in U.addon("store").read_motion(arm, MOTION).layers] == ["Base"]


def test_layers_apply_in_stack_order_the_upper_wins():
    scene, cam, arm, _ = build()
    low, high = hump(), hump(height=-1.0, z=3.5)
    add_key(arm, 21, high, layer="High")
    only_high = U.all_keys(arm)
    add_key(arm, 21, low, layer="Low")  # a new layer goes on top
    assert [x.name for x in U.addon("store").read_motion(arm, MOTION).layers] == ["Base", "High", "Low"]
    assert_on_stroke(scene, cam, arm, 21, low)
    ops().edit_layer(bpy.context, arm, MOTION, "Low", move=1)  # now just above the base, under High
    assert [x.name for x in U.addon("store").read_motion(arm, MOTION).layers] == ["Base", "Low", "High"]
    assert_on_stroke(scene, cam, arm, 21, high)
    assert frames_differing(U.all_keys(arm), only_high)  # around the key, Low still shows through
    # Muted, it gives exactly what the stack gives without it.
    ops().edit_layer(bpy.context, arm, MOTION, "Low", mute=True)
    assert_same_keys(U.all_keys(arm), only_high)


def test_the_base_can_be_replaced_and_the_layers_apply_on_the_new_one():
    scene, cam, arm, _ = build()
    key = hump()
    add_key(arm, 21, key, interval=(14, 28))
    # A new space-time curve: the key applies on it; outside its interval, the new curve's own bake.
    U.add_stroke("Lower", arc(top=1.0, bend=0.05))
    U.bake(stroke="Lower", armature="Rig", from_bone="b0", to_bone="b3", motion="lower")
    lower_only = U.all_keys(arm)
    ops().remove_motion(arm, "lower")
    ops().set_base(bpy.context, arm, MOTION, "Lower", gp_layer="Lines")
    assert_on_stroke(scene, cam, arm, 21, key)
    outside = [f for f in range(FIRST, LAST + 1) if not 14 < f < 28]
    assert_same_keys(keys_at(U.all_keys(arm), outside), keys_at(lower_only, outside))
    # Key lines instead of a curve: the key applies on them.
    for frame, line in zip((1, 21, 41), key_lines()):
        draw("Keys", "Lines", frame, line)
    summary = ops().set_base(bpy.context, arm, MOTION, "Keys", gp_layer="Lines", lines="keys")
    assert summary.sketched_keys[0]["replaces_key_line"]
    assert_on_stroke(scene, cam, arm, 21, key)
    assert_on_stroke(scene, cam, arm, 1, key_lines()[0])
    motion = U.addon("store").read_motion(arm, MOTION)
    assert (motion.base.stroke, motion.settings.lines, [x.name for x in motion.layers]) == ("Keys", "keys",
                                                                                            ["Base", "Over"])


def test_drawing_on_the_motions_over_sketch_layer_then_baking_makes_a_key():
    """The panel's way: Over-sketch Key makes the layer and the keyframe at the current frame; the
    animator draws there; Bake picks the stroke up as a key with the default settings."""
    scene, cam, arm, _ = build()
    scene.frame_set(21)
    bpy.context.view_layer.objects.active = arm
    assert bpy.ops.spacetime_sketch.draw_key() == {'FINISHED'}
    gp = bpy.data.objects["Stroke"]
    assert bpy.context.mode == 'PAINT_GREASE_PENCIL' and gp.data.layers.active.name == "Over-sketch"
    bpy.ops.object.mode_set(mode='OBJECT')
    key = hump()
    draw("Stroke", "Over-sketch", 21, key)
    bpy.context.view_layer.objects.active = arm
    assert bpy.ops.spacetime_sketch.bake() == {'FINISHED'}
    (stored,) = stored_keys(arm, "Over-sketch")
    assert stored.frame == 21 and stored.before is None and not stored.relative
    assert_on_stroke(scene, cam, arm, 21, key)


# --- Point 8: save, reload, rebake --all ---------------------------------------------------------------

def test_save_reload_and_rebake_all_give_identical_keys():
    scene, cam, arm, _ = build()
    add_key(arm, 12, hump(y0=-4.0, y1=0.2, z=1.0), relative=True)
    add_key(arm, 26, hump(y0=0.0, y1=4.2, z=1.0), interval=(20, 33))
    add_key(arm, 21, hump(height=-1.0, z=3.5), layer="Muted")
    ops().edit_layer(bpy.context, arm, MOTION, "Muted", mute=True)
    baked = U.all_keys(arm)
    path = os.path.join(U.tmp_dir(), f"oversketch-{os.getpid()}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    arm = bpy.data.objects["Rig"]
    assert_same_keys(U.all_keys(arm), baked)
    ops().rebake_all(bpy.context, [arm])  # in this Blender, from the file's motion
    assert_same_keys(U.all_keys(arm), baked)
    r = U.run_command(path, "rebake", "--all")  # headless, in another
    assert r.returncode == 0, r.stderr
    bpy.ops.wm.open_mainfile(filepath=path)
    assert_same_keys(U.all_keys(bpy.data.objects["Rig"]), baked)
