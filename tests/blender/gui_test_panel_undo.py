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
