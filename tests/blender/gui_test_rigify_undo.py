"""In Blender's GUI (the undo stack needs a window): a bake on a generated Rigify rig's FK arm, named by
its ORG bones, or on its spine, named by its DEF bones (solved on the visible chain, keyed on torso and
the FK controls, after a probe that poses the controls and puts them back), or on its neck and head,
named by their controls (set frame by frame through Blender's evaluation of the rig, the scene
stepped through the frames and the controls put back), is one undo step, and one
Ctrl+Z (ed.undo) restores the whole rig exactly: no action, no keys, every bone's and constraint's
settings, the pose, the IK/FK switches and the drivers as they were (issue 12, point 5)."""

import bpy

import blender_util as U
from gui_util import view3d
import rig_util as R
import test_rigify_controls as RC


SPINE = ["DEF-spine", "DEF-spine.001", "DEF-spine.002", "DEF-spine.003"]
SPINE_CONTROLS = {"torso", "spine_fk", "spine_fk.001", "spine_fk.002", "spine_fk.003"}
NECK = ["DEF-spine.004", "DEF-spine.005", "DEF-spine.006"]
NECK_CONTROLS = {"neck", "tweak_spine.005", "head"}


def build(line=RC.ORG_LINE, visible=RC.ARM, hint=(0, 0, 1), key_lines=False):
    """Rigify's Basic Human generated (not U.new_scene(): reloading the home file under a live UI would
    swap the window's screen), its left arm in FK, a camera across the line's visible bones and a
    stroke (no pen timing: the bake takes the scene's range), or key lines bent from the line's base
    at the range's first, middle and last frames."""
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = RC.FRAMES
    rig = R.generate_rigify()
    RC.set_fk(rig)
    rest_as = R.chain_rest_as(rig, visible)
    cam, _, gp = R.camera_and_stroke(rig, rest_as, hint, RC.FRAMES, timed=False)
    if key_lines:
        bpy.data.objects.remove(gp)
        first, last = RC.FRAMES
        R.draw_bent_key_lines(R.rest_line_ws(rig, rest_as), R.view_direction(R.rest_line_ws(rig, rest_as), hint),
                              (first, (first + last) // 2, last), (0.6, -0.8, 0.3))
        gp = bpy.data.objects["Stroke"]
    scene.camera = cam
    s = scene.spacetime_sketch
    s.stroke, s.armature, s.from_bone, s.to_bone = gp, rig, line[0], line[-1]
    return rig


def whole_rig(rig):
    """The rig as a bake could change it: R.rig_state with every setting (every bone and constraint setting, the pose, the
    switches), its animation data and the file's actions in use."""
    anim = rig.animation_data
    drivers = [] if anim is None else [(fc.data_path, fc.array_index, fc.driver.expression) for fc in anim.drivers]
    return {
        "rig": R.rig_state(rig, every_setting=True),
        "action": None if anim is None or anim.action is None else anim.action.name,
        "keys": len(U.all_keys(rig)),
        "drivers": drivers,
        "actions in use": sorted(a.name for a in bpy.data.actions if a.users),
    }


def baked_and_undone(keyed, **shot):
    window, area, region = view3d()
    with bpy.context.temp_override(window=window, area=area, region=region):
        rig = build(**shot)
        before = whole_rig(rig)
        bpy.ops.ed.undo_push(message="rig built")
        assert bpy.ops.spacetime_sketch.bake('EXEC_DEFAULT', True) == {'FINISHED'}
        rig = bpy.data.objects["Rig"]
        # The bake did something: the controls are keyed (only them).
        assert rig.animation_data is not None and rig.animation_data.action is not None
        assert {R.bone_of(path) for path, _ in U.all_keys(rig)} == set(keyed)
        assert whole_rig(rig) != before
        bpy.ops.ed.undo()
    rig = bpy.data.objects["Rig"]  # undo reloads the data: look it up again
    assert whole_rig(rig) == before


def test_a_bake_on_the_rigify_fk_arm_is_undone_whole():
    baked_and_undone(RC.CONTROLS)


def test_a_bake_on_the_rigify_spine_is_undone_whole():
    baked_and_undone(SPINE_CONTROLS, line=(SPINE[0], SPINE[-1]), visible=SPINE, hint=(0, 1, 0))


def test_a_bake_on_the_rigify_neck_and_head_is_undone_whole():
    baked_and_undone(NECK_CONTROLS, line=("neck", "head"), visible=NECK, hint=(1, 0, 0), key_lines=True)
