"""Issue 20, point 5, headless in both Blenders: a body line too small to draw on through the camera
(less than a fifth of the frame) or out of it is said, and Frame Body moves the camera so that it
fills about half of the frame, centred, the camera's direction kept."""

import bpy
import numpy as np
import pytest

import blender_util as U

framing = U.addon("framing")
CHAIN = [(0, 0, 0), (0, 0.3, 0), (0, 0.6, 0), (0, 0.9, 0), (0, 1.2, 0)]


def scene_with(orthographic, location=(0, 0, 0)):
    scene = U.new_scene()
    cam = U.add_camera(orthographic=orthographic, location=(40, 0, 0))
    arm = U.add_chain("Rig", CHAIN, location=location)
    bpy.context.view_layer.update()
    return scene, cam, arm


def frame_centre(scene, cam, points_ws):
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector
    frame = np.array([tuple(world_to_camera_view(scene, cam, Vector(p)))[:2] for p in points_ws])
    return 0.5 * (frame.min(axis=0) + frame.max(axis=0))


@pytest.mark.parametrize("orthographic", [False, True])
@pytest.mark.parametrize("location", [(0, 0, 0), (0, 30, 4)])  # (small in the frame; out of it)
def test_a_small_or_outlying_body_is_said_and_framed(orthographic, location):
    scene, cam, arm = scene_with(orthographic, location)
    points_ws = framing.line_points_ws(arm, "b0", "b3")
    span, inside = framing.in_frame(scene, cam, points_ws)
    assert span < framing.SMALL or not inside
    said = framing.advice(scene, cam, points_ws)
    assert said is not None and "Frame Body" in said
    assert ("not all inside" in said) == (not inside)
    rotation = cam.matrix_world.to_quaternion()
    reached = framing.frame_body(scene, cam, points_ws)
    span, inside = framing.in_frame(scene, cam, points_ws)
    assert inside and abs(span - framing.FILL) < 0.03 and abs(reached - span) < 1e-9, (span, inside)
    np.testing.assert_allclose(frame_centre(scene, cam, points_ws), (0.5, 0.5), atol=0.03)
    assert rotation.rotation_difference(cam.matrix_world.to_quaternion()).angle < 1e-6  # (its direction kept)
    assert framing.advice(scene, cam, points_ws) is None


def test_a_body_big_enough_is_left_alone_and_the_operator_frames_the_active_motions_camera():
    scene, cam, arm = scene_with(orthographic=True)
    cam.data.ortho_scale = 3.0  # (the line 0..1.2 in a frame -1.5..1.5 wide: 40%)
    points_ws = framing.line_points_ws(arm, "b0", "b3")
    assert framing.advice(scene, cam, points_ws) is None
    cam.data.ortho_scale = 30.0
    U.add_stroke("Stroke", np.column_stack([np.zeros(30), np.linspace(-1, 1, 30), np.zeros(30)]))
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3")
    bpy.context.view_layer.objects.active = arm
    assert bpy.ops.spacetime_sketch.frame_body() == {'FINISHED'}
    assert abs(framing.in_frame(scene, cam, points_ws)[0] - framing.FILL) < 0.03


def test_quick_start_says_when_the_body_is_too_small_to_draw_on():
    scene, cam, arm = scene_with(orthographic=True)  # (the line spans 6% of the camera's 20-unit frame)
    bpy.context.view_layer.objects.active = arm
    name, gp, done = U.addon("quick").quick_start(bpy.context, arm)
    assert any("spans 6% of camera 'Camera''s frame" in d and "Frame Body" in d for d in done), done
    from test_live_messages import draw_panels
    seen = []
    bpy.context.view_layer.objects.active = arm
    draw_panels(seen, set())
    assert "Body small in frame (6%)" in seen, seen  # (the panel's Frame Body box, before the first stroke)
    cam.data.ortho_scale = 3.0
    bpy.data.objects.remove(gp)
    arm.spacetime_sketch.motions.clear()
    name, gp, done = U.addon("quick").quick_start(bpy.context, arm)
    assert not any("Frame Body" in d for d in done), done
