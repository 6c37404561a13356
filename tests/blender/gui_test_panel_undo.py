"""In Blender's GUI: the sidebar panel is there in the 3D view, and a bake is one undo step that
Ctrl+Z takes back whole (keys, action, and the bone settings it changed)."""

import bpy
import numpy as np

import blender_util as U
from gui_util import view3d


def build():
    # Not U.new_scene(): reloading the home file under a live UI would swap the window's screen.
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    U.add_camera(orthographic=True)
    n = 30
    y = np.linspace(-7, 7, n)
    gp = U.add_stroke("Stroke", np.column_stack([np.zeros(n), y, 2 - 0.08 * y ** 2]))
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0)])
    s = bpy.context.scene.spacetime_sketch
    s.stroke, s.armature, s.from_bone, s.to_bone = gp, arm, "b0", "b2"


def test_panel_is_in_the_sidebar():
    panel = bpy.types.SPACETIME_SKETCH_PT_bake
    assert (panel.bl_space_type, panel.bl_region_type, panel.bl_category) == ('VIEW_3D', 'UI', "Space-Time")
    window, area, _ = view3d()
    assert any(r.type == 'UI' for r in area.regions)


def test_bake_is_one_undo_step():
    window, area, region = view3d()
    with bpy.context.temp_override(window=window, area=area, region=region):
        build()
        bpy.ops.ed.undo_push(message="scene built")
        assert bpy.ops.spacetime_sketch.bake('EXEC_DEFAULT', True) == {'FINISHED'}
        arm = bpy.data.objects["Rig"]
        assert arm.animation_data is not None and arm.animation_data.action is not None
        assert arm.data.bones["b1"].inherit_scale == 'NONE'
        assert len(U.all_keys(arm)) > 0
        bpy.ops.ed.undo()
    arm = bpy.data.objects["Rig"]  # undo reloads the data: look it up again
    assert arm.animation_data is None or arm.animation_data.action is None
    assert arm.data.bones["b1"].inherit_scale == 'FULL'
    assert not any(a.users for a in bpy.data.actions)


def test_a_bake_with_a_wave_a_twist_and_a_secondary_line_is_one_undo_step():
    """Bake on a motion refined with a wave, a twist and a secondary line (a wing off b1, its key
    lines looping and following the body): the main line and the wing keyed in one step, which one
    Ctrl+Z (ed.undo) takes back whole."""
    import rig_util as R
    from sketch_util import draw
    window, area, region = view3d()
    with bpy.context.temp_override(window=window, area=area, region=region):
        build()
        for obj in list(bpy.data.objects):
            if obj.type == 'ARMATURE':
                bpy.data.objects.remove(obj)
        bones = [dict(name=f"b{k}", head=(0, k, 0), tail=(0, k + 1, 0), parent=f"b{k - 1}" if k else None,
                      connect=bool(k)) for k in range(3)]
        bones += [dict(name="w0", head=(0, 1.5, 0), tail=(0, 1.5, 1), parent="b1"),
                  dict(name="w1", head=(0, 1.5, 1), tail=(0, 1.5, 2), parent="w0", connect=True)]
        arm = R.add_armature("Rig", bones)
        ops = U.addon("operations")
        scene = bpy.context.scene
        scene.frame_start, scene.frame_end = 1, 30
        U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", frames=(1, 30))
        y = np.linspace(-3.0, 3.0, 120)
        draw("Sketch", "Wave", 1, np.column_stack([np.zeros_like(y), y, 5.0 + 0.4 * np.sin(2.0 * np.pi * (y + 3.0) / 3.0)]))
        ops.add_wave(bpy.context, arm, "b0-b2", "Sketch", "Wave", 1, cycles=1.0)
        ops.add_twist(bpy.context, arm, "b0-b2", [(0.0, 1, 0.0), (1.0, 30, 45.0)])
        for frame, z in ((1, 1.0), (5, 0.3)):
            draw("Wings", "Flap", frame, np.column_stack([np.zeros(10), np.full(10, 1.5), np.linspace(z, z + 2, 10)]))
        ops.add_secondary(bpy.context, arm, "b0-b2", "w0", "w1", "Wings", "Flap", loop=10.0, follow_body=True)
        arm.animation_data_clear()
        for obj in bpy.context.view_layer.objects:
            obj.select_set(obj == arm)
        bpy.context.view_layer.objects.active = arm
        bpy.ops.ed.undo_push(message="refined motion, no keys")
        assert bpy.ops.spacetime_sketch.bake('EXEC_DEFAULT', True) == {'FINISHED'}
        arm = bpy.data.objects["Rig"]
        keyed = {path.split('"')[1] for path, _ in U.all_keys(arm)}
        assert {"b0", "b1", "b2", "w0", "w1"} <= keyed, keyed
        bpy.ops.ed.undo()
    arm = bpy.data.objects["Rig"]  # undo reloads the data: look it up again
    assert arm.animation_data is None or arm.animation_data.action is None or not U.all_keys(arm)
