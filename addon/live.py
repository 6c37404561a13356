# SPDX-License-Identifier: GPL-3.0-or-later
"""Live motions (issue 14, point 1): a motion whose Live switch is on is baked again as soon as a
stroke is finished on one of the Grease Pencil layers it reads, in the stroke's own undo step.

How (verified in both Blenders: ../shared/reference/blender-live.md): a handler or a timer cannot put
a bake into the stroke's undo step (Grease Pencil's draw operator pushes its step as it finishes),
but a macro can. Draw (Live) is the macro of Grease Pencil's own brush stroke and Live Re-bake,
bound to the left mouse button in the Grease Pencil Brush Stroke keymap (where both Blenders read the
draw tool's click, with a brush): one undo step holds the stroke and its re-bake, so one Ctrl+Z takes both back.
Live Re-bake does nothing when no live motion reads the layer drawn on; it never runs mid-stroke
(the macro's second step starts when the stroke is finished), and nothing re-bakes when a file with
live motions is opened. A stroke the motion cannot use leaves its last good keys in place: the
reason shows in the status bar and in the panel (the motion's Live message).
"""

import bpy

from .errors import BakeError
from .quick import BASE_ROLES

# (only the keymap whose poll needs a brush: in 4.3 as Debian ships it, with no brush assets, the
# brush stroke would crash Blender from the Paint Mode keymap)
KEYMAPS = ("Grease Pencil Brush Stroke",)
_keymap_items = []


def live_motions_reading(gp_name, gp_layer):
    """[(armature object, motion name)] of the live motions, in every armature of the file, that
    read Grease Pencil layer `gp_layer` of object `gp_name` (their base, an over-sketch, wave or
    secondary layer)."""
    out = []
    for arm in bpy.data.objects:
        if arm.type != 'ARMATURE':
            continue
        for item in arm.spacetime_sketch.motions:
            if item.live and any(layer.stroke is not None and layer.stroke.name == gp_name
                                 and layer.gp_layer == gp_layer for layer in item.layers):
                out.append((arm, item.name))
    return out


def _switching_base(gp_name, gp_layer):
    """[(armature object, motion name)] of the live motions whose base is read from the other base
    role's layer of that Grease Pencil object (Quick Start's Path and Keys): drawing on Keys makes
    key lines the motion's base, drawing on Path a space-time curve."""
    if gp_layer not in BASE_ROLES:
        return []
    out = []
    for arm in bpy.data.objects:
        if arm.type != 'ARMATURE':
            continue
        for item in arm.spacetime_sketch.motions:
            base = item.layers[0] if len(item.layers) else None
            if item.live and base is not None and base.stroke is not None and base.stroke.name == gp_name \
                    and base.gp_layer in BASE_ROLES and base.gp_layer != gp_layer:
                out.append((arm, item.name))
    return out


def rebake_live(context, gp_name, gp_layer, report):
    """Bakes again every live motion that reads layer `gp_layer` of Grease Pencil object `gp_name`
    (and makes it the base of those whose base is the other base role's layer: quick.py). A motion
    that cannot use the strokes keeps its last keys: why goes to its Live message and to
    report({'WARNING'}, ...). Returns the names of the motions baked."""
    from . import operations
    baked = []
    switching = _switching_base(gp_name, gp_layer)
    reading = [m for m in live_motions_reading(gp_name, gp_layer) if m not in switching]
    for arm, name in reading + switching:
        try:
            if (arm, name) in switching:
                operations.set_base(context, arm, name, gp_name, gp_layer=gp_layer, lines=BASE_ROLES[gp_layer])
            else:
                operations.rebake(context, arm, name)
        except BakeError as exc:  # (the last good keys stay: a refused bake writes nothing)
            arm.spacetime_sketch.motions[name].live_error = str(exc)
            report({'WARNING'}, f"Live: motion {name!r} of {arm.name!r} kept its keys: {exc}")
        else:
            arm.spacetime_sketch.motions[name].live_error = ""
            baked.append(name)
    return baked


class SPACETIME_SKETCH_OT_live_bake(bpy.types.Operator):
    """Bake again the live motions that read the Grease Pencil layer just drawn on (Draw (Live)'s
    second step)"""

    bl_idname = "spacetime_sketch.live_bake"
    bl_label = "Live Re-bake"
    bl_options = {'REGISTER', 'UNDO', 'INTERNAL'}

    def execute(self, context):
        gp = context.active_object
        if gp is None or gp.type != 'GREASEPENCIL' or gp.data.layers.active is None:
            return {'FINISHED'}
        rebake_live(context, gp.name, gp.data.layers.active.name, self.report)
        return {'FINISHED'}


class SPACETIME_SKETCH_OT_draw_live(bpy.types.Macro):
    """Draw a stroke, then bake again the live motions that read its layer (one undo step)"""

    bl_idname = "spacetime_sketch.draw_live"
    bl_label = "Draw (Live)"
    bl_options = {'REGISTER', 'UNDO'}


def register():
    bpy.utils.register_class(SPACETIME_SKETCH_OT_live_bake)
    bpy.utils.register_class(SPACETIME_SKETCH_OT_draw_live)
    SPACETIME_SKETCH_OT_draw_live.define("GREASE_PENCIL_OT_brush_stroke")
    SPACETIME_SKETCH_OT_draw_live.define("SPACETIME_SKETCH_OT_live_bake")
    keyconfigs = bpy.context.window_manager.keyconfigs
    addon = keyconfigs.addon if keyconfigs is not None else None
    if addon is None:  # (background mode: no keymaps, nothing is drawn by hand)
        return
    for name in KEYMAPS:
        km = addon.keymaps.new(name=name, space_type='EMPTY', region_type='WINDOW')
        _keymap_items.append((km, km.keymap_items.new(SPACETIME_SKETCH_OT_draw_live.bl_idname, 'LEFTMOUSE', 'PRESS')))


def unregister():
    for km, kmi in _keymap_items:
        try:
            km.keymap_items.remove(kmi)
        except (ReferenceError, RuntimeError):
            pass
    _keymap_items.clear()
    bpy.utils.unregister_class(SPACETIME_SKETCH_OT_draw_live)
    bpy.utils.unregister_class(SPACETIME_SKETCH_OT_live_bake)
