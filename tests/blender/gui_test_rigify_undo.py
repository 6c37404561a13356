"""In Blender's GUI (the undo stack needs a window): a bake on a generated Rigify rig's FK arm, named by
its ORG bones, is one undo step, and one Ctrl+Z (ed.undo) restores the whole rig exactly: no action,
no keys, every bone's and constraint's settings, the pose, the IK/FK switches and the drivers as they
were (issue 12, point 5)."""

import bpy
import numpy as np

import blender_util as U
import rig_util as R
import test_hand_made_rigs as H
import test_rigify_controls as RC


def view3d():
    for window in bpy.context.window_manager.windows:
        for area in window.screen.areas:
            if area.type == 'VIEW_3D':
                region = next(r for r in area.regions if r.type == 'WINDOW')
                return window, area, region
    raise AssertionError("no 3D view in the GUI")


def build():
    """Rigify's Basic Human generated (not U.new_scene(): reloading the home file under a live UI would
    swap the window's screen), its left arm in FK, a camera across the arm and a stroke (no pen timing:
    the bake takes the scene's range)."""
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = RC.FRAMES
    R.enable_rigify()
    assert bpy.ops.object.armature_basic_human_metarig_add() == {'FINISHED'}
    metarig = bpy.context.active_object
    before = set(bpy.data.objects)
    assert bpy.ops.pose.rigify_generate() == {'FINISHED'}
    (rig,) = [o for o in set(bpy.data.objects) - before if o.type == 'ARMATURE']
    rig.name = "Rig"
    metarig.hide_set(True)
    bpy.context.view_layer.objects.active = rig
    RC.set_fk(rig)
    bones = rig.data.bones
    rest_as = np.array([bones["ORG-upper_arm.L"].head_local, bones["ORG-forearm.L"].head_local,
                        bones["ORG-hand.L"].head_local, bones["ORG-hand.L"].tail_local], dtype=np.float64)
    line_ws = R.rest_line_ws(rig, rest_as)
    cam = R.add_fitted_camera(line_ws, R.view_direction(line_ws, (0, 0, 1), tilt=0.2), orthographic=False,
                              frames=RC.FRAMES)
    scene.camera = cam
    shape, _ = R.stroke_shape("arc_steady")
    gp = U.add_stroke("Stroke", R.fitted_stroke_ws(cam, line_ws, shape, width_factor=1.1))
    s = scene.spacetime_sketch
    s.stroke, s.armature, s.from_bone, s.to_bone = gp, rig, RC.ORG_LINE[0], RC.ORG_LINE[1]
    return rig


def whole_rig(rig):
    """The rig as a bake could change it: H.rig_state (every bone and constraint setting, the pose, the
    switches), its animation data and the file's actions in use."""
    anim = rig.animation_data
    drivers = [] if anim is None else [(fc.data_path, fc.array_index, fc.driver.expression) for fc in anim.drivers]
    return {
        "rig": H.rig_state(rig),
        "action": None if anim is None or anim.action is None else anim.action.name,
        "keys": len(U.all_keys(rig)),
        "drivers": drivers,
        "actions in use": sorted(a.name for a in bpy.data.actions if a.users),
    }


def test_a_bake_on_the_rigify_fk_arm_is_undone_whole():
    window, area, region = view3d()
    with bpy.context.temp_override(window=window, area=area, region=region):
        rig = build()
        before = whole_rig(rig)
        bpy.ops.ed.undo_push(message="rig built")
        assert bpy.ops.spacetime_sketch.bake('EXEC_DEFAULT', True) == {'FINISHED'}
        rig = bpy.data.objects["Rig"]
        # The bake did something: the FK controls are keyed (only them).
        assert rig.animation_data is not None and rig.animation_data.action is not None
        assert {R.bone_of(path) for path, _ in U.all_keys(rig)} == set(RC.CONTROLS)
        assert whole_rig(rig) != before
        bpy.ops.ed.undo()
    rig = bpy.data.objects["Rig"]  # undo reloads the data: look it up again
    assert whole_rig(rig) == before
