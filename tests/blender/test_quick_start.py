"""Quick Start (issue 14, point 2), headless: from a rig to a first motion without filling a form.
The view-dependent parts (the camera made from the view, looking through it, the pen) are in
gui_test_quick_start.py."""

import bpy
import numpy as np
import pytest
from mathutils import Matrix

import blender_util as U
import sketch_util as S

quick = U.addon("quick")
BakeError = U.addon("errors").BakeError


def scene_with_rig(camera=True):
    U.new_scene()
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = S.FIRST, S.LAST
    scene.frame_current = 5
    if camera:
        U.add_camera(orthographic=True)
    arm = U.add_chain("Rig", S.HEADS)
    # A branch off b1, shorter than the chain b1-b3: the longest chain must not take it.
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode='EDIT')
    side = arm.data.edit_bones.new("side")
    side.head, side.tail = (0, 1.0, 0), (0, 1.0, 0.7)
    side.parent = arm.data.edit_bones["b0"]
    bpy.ops.object.mode_set(mode='OBJECT')
    return scene, arm


pose_select = U.pose_mode_with


def test_quick_start_makes_a_live_motion_on_a_path_layer_and_draw_mode():
    scene, arm = scene_with_rig()
    pose_select(arm, set())
    assert bpy.ops.spacetime_sketch.quick_start() == {'FINISHED'}
    store = arm.spacetime_sketch
    assert len(store.motions) == 1
    item = store.motions[0]
    # No bone chosen: the longest chain from the root (b0 to b3, not the side branch).
    assert (item.name, item.from_bone, item.to_bone, item.live) == ("b0-b3", "b0", "b3", True)
    assert item.camera == scene.camera
    gp = bpy.context.active_object
    assert gp.type == 'GREASEPENCIL' and bpy.context.mode == 'PAINT_GREASE_PENCIL'
    assert [layer.name for layer in gp.data.layers] == list(quick.ROLES)
    assert gp.data.layers.active.name == "Path"
    assert len(gp.data.materials) == 1
    base = item.layers[0]
    assert (base.stroke, base.gp_layer) == (gp, "Path")
    # The Path layer has its keyframe at the current frame; the plane strokes are drawn on goes
    # through the line's first joint.
    assert [f.frame_number for f in gp.data.layers["Path"].frames] == [5]
    np.testing.assert_allclose(gp.location, arm.matrix_world @ arm.data.bones["b0"].head_local, atol=1e-6)
    assert bpy.context.scene.tool_settings.gpencil_sculpt.lock_axis == 'VIEW'


def test_the_first_stroke_drawn_is_a_motion():
    scene, arm = scene_with_rig()
    name, gp, _ = quick.quick_start(bpy.context, arm)
    assert name == "b0-b3"
    before = U.all_keys(arm)
    assert not before
    stroke = S.arc()
    S.draw(gp.name, "Path", 5, stroke)
    bpy.context.view_layer.objects.active = gp
    gp.data.layers.active = gp.data.layers["Path"]
    assert bpy.ops.spacetime_sketch.live_bake() == {'FINISHED'}
    item = arm.spacetime_sketch.motions[name]
    assert item.live_error == ""
    assert U.all_keys(arm)
    # Blender's evaluation puts the body on the stroke (path following) through the motion.
    cam = scene.camera
    for frame in (S.FIRST + 8, (S.FIRST + S.LAST) // 2, S.LAST - 8):
        near, _ = S.off_stroke(scene, cam, arm, frame, stroke)
        assert near < 2e-3, (frame, near)


def test_drawing_on_the_keys_layer_makes_key_lines_the_base():
    scene, arm = scene_with_rig()
    name, gp, _ = quick.quick_start(bpy.context, arm)
    lines = S.key_lines()
    for frame, points in zip((S.FIRST, 21, S.LAST), lines):
        S.draw(gp.name, "Keys", frame, points)
    bpy.context.view_layer.objects.active = gp
    gp.data.layers.active = gp.data.layers["Keys"]
    assert bpy.ops.spacetime_sketch.live_bake() == {'FINISHED'}
    item = arm.spacetime_sketch.motions[name]
    assert item.live_error == ""
    assert item.layers[0].gp_layer == "Keys" and item.lines == "keys"
    for frame, points in zip((S.FIRST, 21, S.LAST), lines):
        S.assert_on_stroke(scene, scene.camera, arm, frame, points)
    # Drawing on Path again makes the space-time curve the base once more.
    S.draw(gp.name, "Path", 5, S.arc())
    gp.data.layers.active = gp.data.layers["Path"]
    assert bpy.ops.spacetime_sketch.live_bake() == {'FINISHED'}
    assert item.layers[0].gp_layer == "Path" and item.lines == "curve" and item.live_error == ""


def test_the_body_line_from_the_selection():
    scene, arm = scene_with_rig()

    def line():
        pick = quick.body_line(arm, bpy.context.selected_pose_bones or [], bpy.context.active_pose_bone)
        return pick.first, pick.last

    def pose_select(arm, names, active=None):  # (4.3 selects the bone made active: unselected again)
        U.pose_mode_with(arm, names, active)
        for pb in arm.pose.bones:
            (pb if hasattr(pb, "select") else pb.bone).select = pb.name in names
        assert {b.name for b in bpy.context.selected_pose_bones or []} == set(names)
    pose_select(arm, {"b1", "b3"}, active="b1")
    assert line() == ("b1", "b3")
    pose_select(arm, {"b1"}, active="b1")  # one bone: the longest chain down from it
    assert line() == ("b1", "b3")
    pose_select(arm, {"side"}, active="b1")  # (the one selected, not the active one)
    assert line() == ("side", "side")
    # An unselected active bone is no choice: the longest chain by length from the root.
    pose_select(arm, set(), active="side")
    assert line() == ("b0", "b3")
    pose_select(arm, {"b0", "b1", "b2"}, active="b0")
    with pytest.raises(BakeError, match=r"select two bones .*\(3 are selected\)"):
        line()
    pose_select(arm, {"b0", "b1", "b2", "b3", "side"}, active="side")  # every bone: no choice either
    assert line() == ("b0", "b3")


def test_without_a_camera_or_a_view_nothing_is_made():
    scene, arm = scene_with_rig(camera=False)
    objects = set(bpy.data.objects.keys())
    with pytest.raises(BakeError, match="has no camera and there is no 3D view"):
        quick.quick_start(bpy.context, arm)
    assert set(bpy.data.objects.keys()) == objects and not len(arm.spacetime_sketch.motions)


class _View:
    """What camera_from_view reads of a 3D view's region (RegionView3D)."""

    def __init__(self, view_matrix, window_matrix, perspective, distance=10.0):
        self.view_matrix, self.window_matrix = Matrix(view_matrix), Matrix(window_matrix)
        self.is_perspective, self.view_distance = perspective, distance


@pytest.mark.parametrize("perspective", [True, False])
def test_a_camera_made_from_the_view_sees_what_the_view_sees(perspective):
    scene, arm = scene_with_rig(camera=False)
    scene.render.resolution_x, scene.render.resolution_y = 1600, 900  # (the view's own aspect below)
    view_to_world = Matrix.LocRotScale((7.0, -6.0, 5.0), Matrix.Rotation(0.9, 3, 'X').to_quaternion()
                                       @ Matrix.Rotation(0.3, 3, 'Y').to_quaternion(), None)
    aspect = 1600 / 900
    if perspective:  # a 50 degree field across x
        fx = 1.0 / np.tan(np.radians(25.0))
        window = [[fx, 0, 0, 0], [0, fx * aspect, 0, 0], [0, 0, -1.002, -0.2], [0, 0, -1, 0]]
    else:  # 12 units across x
        window = [[2 / 12, 0, 0, 0], [0, 2 / 12 * aspect, 0, 0], [0, 0, -0.002, -1], [0, 0, 0, 1]]
    view = _View(view_to_world.inverted(), window, perspective)
    cam = quick.camera_from_view(bpy.context, view)
    bpy.context.view_layer.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    projection = cam.calc_matrix_camera(depsgraph, x=1600, y=900)
    points_ws = np.array([[1.0, 2.0, 0.5], [-2.0, 0.0, 1.0], [3.0, 3.0, -1.0]])
    for p in points_ws:
        p4 = np.append(p, 1.0)
        by_view = np.array(view.window_matrix) @ np.array(view.view_matrix) @ p4
        by_camera = np.array(projection) @ np.array(cam.matrix_world.inverted()) @ p4
        np.testing.assert_allclose(by_camera[:2] / by_camera[3], by_view[:2] / by_view[3], atol=1e-5)
