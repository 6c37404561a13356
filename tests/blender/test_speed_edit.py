"""Set Speed and Even Speed (issue 14, point 4), headless in both Blenders: in Grease Pencil edit
mode, the selected points of a live motion's space-time curve re-timed, and the motion baked again
by the operator itself. Measured with Blender's evaluation: where the body's centre of mass is
along the stroke at each frame."""

import bpy
import numpy as np
import pytest

import blender_util as U
from sketch_util import distance_to_polyline

FRAMES = (1, 201)
CHAIN = ["b0", "b1", "b2", "b3"]


def arc(n=61):
    y = np.linspace(-8.0, 8.0, n)
    return np.column_stack([np.zeros(n), y, 2.0 - 0.03 * y ** 2])


def scene_with(delta_time):
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = FRAMES
    U.add_camera(orthographic=True)
    gp = U.add_stroke("Stroke", arc(), delta_time)
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 0.4, 0), (0, 0.8, 0), (0, 1.2, 0), (0, 1.6, 0)])
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3", frames=FRAMES, behavior="path",
           timing="pen")
    arm.spacetime_sketch.motions[0].live = True
    return scene, gp, arm


def arc_length_of(points):
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def centre_along(scene, arm):
    """Per frame: the arc length along the stroke of the point nearest to the body's centre of mass
    (Blender's evaluation)."""
    stroke = arc()[:, 1:]
    s = arc_length_of(stroke)
    a, d = stroke[:-1], np.diff(stroke, axis=0)
    out = []
    for frame in range(FRAMES[0], FRAMES[1] + 1):
        j = U.evaluated_joints_ws(scene, arm, CHAIN, frame)[:, 1:]
        seg = np.linalg.norm(np.diff(j, axis=0), axis=1)
        centre = ((j[1:] + j[:-1]) * 0.5 * seg[:, None]).sum(axis=0) / seg.sum()
        assert distance_to_polyline(centre[None, :], stroke).max() < 0.1  # (on the curve: path following)
        x = np.clip(np.einsum("ij,ij->i", centre - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
        k = np.argmin(np.linalg.norm(a + x[:, None] * d - centre, axis=1))  # (the nearest segment)
        out.append(s[k] + x[k] * np.linalg.norm(d[k]))
    return np.array(out)


def frames_between(along, s_a, s_b):
    """How many frames the centre takes from arc length s_a to s_b (crossings interpolated)."""
    frames = np.arange(FRAMES[0], FRAMES[1] + 1, dtype=float)
    return np.interp(s_b, along, frames) - np.interp(s_a, along, frames)


def edit_mode_selecting(gp, first, last):
    bpy.context.view_layer.objects.active = gp
    gp.select_set(True)
    bpy.ops.object.mode_set(mode='EDIT')
    drawing = gp.data.layers["Lines"].frames[0].drawing
    sel = drawing.attributes.get(".selection") or drawing.attributes.new(".selection", 'BOOLEAN', 'POINT')
    values = np.zeros(len(drawing.attributes["position"].data), bool)
    values[first:last + 1] = True
    sel.data.foreach_set("value", values)
    return drawing


def times_of(drawing):
    values = np.empty(len(drawing.attributes["position"].data), np.float32)
    drawing.attributes["delta_time"].data.foreach_get("value", values)
    return values.astype(np.float64)


def speed_at(along, s_at):
    """The centre's speed along the stroke (arc length per frame) when it passes arc length s_at."""
    frames = np.arange(FRAMES[0], FRAMES[1] + 1, dtype=float)
    f = np.interp(s_at, along, frames)
    return (np.interp(f + 2.0, frames, along) - np.interp(f - 2.0, frames, along)) / 4.0


def test_set_speed_makes_the_body_faster_over_the_selection_and_live_bakes_it():
    even = arc_length_of(arc()) / arc_length_of(arc())[-1] * 2.0  # drawn in 2 s at an even speed
    scene, gp, arm = scene_with(even)
    keys_before = U.all_keys(arm)
    along = centre_along(scene, arm)
    s = arc_length_of(arc())
    first, last = 24, 40  # well inside the body's path (its centre passes there mid-motion)
    inside, outside = s[32], s[50]  # the selection's middle; beyond the ease, after it
    before = speed_at(along, inside), speed_at(along, outside)
    drawing = edit_mode_selecting(gp, first, last)
    assert bpy.ops.spacetime_sketch.set_speed(factor=2.0, ease=0.5) == {'FINISHED'}
    times = times_of(drawing)
    steps, old = np.diff(times), np.diff(even)
    np.testing.assert_allclose(steps[first:last], old[first:last] / 2.0, rtol=1e-5)  # twice as fast there
    assert (steps <= old + 1e-6).all() and steps[0] == pytest.approx(old[0])  # eased, not beyond
    bpy.ops.object.mode_set(mode='OBJECT')
    # Baked again by the operator (Live). The motion keeps its frames, and the drawing now takes less
    # time: where the pen's speed is unchanged the body is slower by the new time over the old
    # (those parts take a larger share of the frames); over the selection, twice as fast as that.
    keys = U.all_keys(arm)
    assert any(not np.array_equal(keys[k], keys_before[k]) for k in keys_before)
    along = centre_along(scene, arm)
    rescale = times[-1] / even[-1]
    assert speed_at(along, outside) / before[1] == pytest.approx(rescale, rel=0.08)  # (0.84 for 0.80)
    assert speed_at(along, inside) / before[0] == pytest.approx(2.0 * rescale, rel=0.03)  # (1.57 for 1.59)


def test_even_speed_makes_the_body_move_at_a_constant_speed_and_a_stroke_without_timing_gets_some():
    # A pen slow on the first half, fast on the second.
    s = arc_length_of(arc())
    slow_fast = np.where(s < s[-1] / 2, 3.0 * s, 1.5 * s[-1] + 0.6 * (s - s[-1] / 2)) / s[-1]
    scene, gp, arm = scene_with(slow_fast)
    along = centre_along(scene, arm)
    middle = slice(10, 191)  # (the pen is fast from about frame 167)
    steps = np.diff(along[middle])
    assert steps.max() > 2.5 * steps.min()  # uneven before
    drawing = edit_mode_selecting(gp, 0, len(arc()) - 1)
    assert bpy.ops.spacetime_sketch.even_speed() == {'FINISHED'}
    bpy.ops.object.mode_set(mode='OBJECT')
    steps = np.diff(centre_along(scene, arm)[middle])
    assert steps.max() < 1.15 * steps.min(), (steps.min(), steps.max())  # even now
    # A stroke drawn without timing gets an even one to edit (as long as the scene's range).
    scene, gp, arm = scene_with(None)
    drawing = edit_mode_selecting(gp, 10, 20)
    assert bpy.ops.spacetime_sketch.set_speed(factor=0.5, ease=0.5) == {'FINISHED'}
    times = times_of(drawing)
    steps = np.diff(times)
    assert times[0] == 0.0 and (steps > 0).all()
    np.testing.assert_allclose(steps[10:20] / np.diff(s)[10:20], 2.0 * steps[40] / np.diff(s)[40], rtol=1e-4)
    seconds = (FRAMES[1] - FRAMES[0]) / scene.render.fps
    assert times[-1] > seconds  # (slower there: longer than the even timing's whole)


def test_without_a_selection_nothing_changes():
    even = arc_length_of(arc()) / arc_length_of(arc())[-1] * 2.0
    scene, gp, arm = scene_with(even)
    keys = U.all_keys(arm)
    drawing = edit_mode_selecting(gp, 0, -1)
    drawing.attributes[".selection"].data.foreach_set("value", np.zeros(len(arc()), bool))
    with pytest.raises(RuntimeError, match="select two or more neighbouring points"):
        bpy.ops.spacetime_sketch.set_speed(factor=2.0)
    np.testing.assert_array_equal(times_of(drawing), even.astype(np.float32))
    bpy.ops.object.mode_set(mode='OBJECT')
    assert all(np.array_equal(U.all_keys(arm)[k], keys[k]) for k in keys)
