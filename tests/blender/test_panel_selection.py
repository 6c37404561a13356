"""The panel's From Selected Bones button: two bones picked in pose mode become the body line's ends."""

import bpy
import pytest

import blender_util as U


pose_mode_with = U.pose_mode_with


def test_selected_bones_fill_the_line_ends():
    U.new_scene()
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0)])
    pose_mode_with(arm, {"b0", "b2"}, active="b0")
    assert bpy.ops.spacetime_sketch.use_selected_bones() == {'FINISHED'}
    s = bpy.context.scene.spacetime_sketch
    # b0 is b2's ancestor: it is the From end whichever was picked last.
    assert (s.armature, s.from_bone, s.to_bone) == (arm, "b0", "b2")


def test_one_selected_bone_is_a_one_segment_line():
    U.new_scene()
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 1, 0), (0, 2, 0)])
    pose_mode_with(arm, {"b1"}, active="b1")
    assert bpy.ops.spacetime_sketch.use_selected_bones() == {'FINISHED'}
    s = bpy.context.scene.spacetime_sketch
    assert (s.armature, s.from_bone, s.to_bone) == (arm, "b1", "b1")


def test_three_selected_bones_are_refused_and_change_nothing():
    U.new_scene()
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0)])
    s = bpy.context.scene.spacetime_sketch
    s.from_bone, s.to_bone = "keep", "these"
    pose_mode_with(arm, {"b0", "b1", "b2"}, active="b1")
    with pytest.raises(RuntimeError, match="select one bone or two bones, 3 are selected"):
        bpy.ops.spacetime_sketch.use_selected_bones()
    assert (s.armature, s.from_bone, s.to_bone) == (None, "keep", "these")
