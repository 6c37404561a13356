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

from . import compat, store
from .errors import BakeError
from .quick import BASE_ROLES



def live_motions_reading(gp_name, gp_layer):
    """[(armature object, motion name)] of the live motions, in every armature of the file, that
    read Grease Pencil layer `gp_layer` of object `gp_name` (their base, an over-sketch, wave or
    secondary layer)."""
    return [(arm, item.name) for arm, item in store.stored_motions()
            if item.live and any(layer.stroke is not None and layer.stroke.name == gp_name
                                 and layer.gp_layer == gp_layer for layer in item.layers)]


def _switching_base(gp_name, gp_layer):
    """[(armature object, motion name)] of the live motions whose base is read from the other base
    role's layer of that Grease Pencil object (Quick Start's Path and Keys): drawing on Keys makes
    key lines the motion's base, drawing on Path a space-time curve."""
    if gp_layer not in BASE_ROLES:
        return []
    out = []
    for arm, item in store.stored_motions():
        base = item.layers[0] if len(item.layers) else None
        if item.live and base is not None and base.stroke is not None and base.stroke.name == gp_name \
                and base.gp_layer in BASE_ROLES and base.gp_layer != gp_layer:
            out.append((arm, item.name))
    return out


def rebake_motions(context, motions, report, base_from=None):
    """Bakes again each (armature object, motion name) of `motions`; with `base_from` (Grease Pencil
    object name, layer name), makes that layer their base first (quick.py's switch of base role). A
    motion that cannot use the strokes keeps its last keys: why goes to its Live message and to
    report({'WARNING'}, ...); it is stamped all the same (watch.py: those strokes were tried).
    Returns the (armature name, motion name) of those baked."""
    from . import operations, watch
    baked = []
    for arm, name in motions:
        try:
            if base_from is not None:
                summary = operations.set_base(context, arm, name, base_from[0], gp_layer=base_from[1],
                                              lines=BASE_ROLES[base_from[1]])
            else:
                summary = operations.rebake(context, arm, name)
        except BakeError as exc:  # (the last good keys stay: a refused bake writes nothing)
            arm.spacetime_sketch.motions[name].live_error = str(exc)
            watch.stamp(arm, name)
            report({'WARNING'}, f"Live: motion {name!r} of {arm.name!r} kept its keys: {exc}")
        else:
            arm.spacetime_sketch.motions[name].live_error = ""
            baked.append((arm.name, name))
            if getattr(summary, "scene_range", None) is not None:  # (the status bar says what changed)
                report({'INFO'}, f"Live: {summary.short_line()}")
    return baked


def rebake_live(context, gp_name, gp_layer, report, skip=(), drawn=True):
    """Bakes again every live motion that reads layer `gp_layer` of Grease Pencil object `gp_name`
    (and, when a stroke was `drawn` there (or erased, smoothed: a brush stroke) and the layer still
    holds one, makes it the base of those whose base is the other base role's layer: quick.py).
    Motions in `skip` ((armature name, motion name)) are left alone. Returns the (armature name, motion name) of those baked (rebake_motions)."""
    gp = bpy.data.objects.get(gp_name)
    layer = compat.find_layer(gp, gp_layer) if gp is not None and gp.type == 'GREASEPENCIL' else None
    # (a stroke drawn, erased or smoothed there; not when the layer was left with none to read)
    drawn = drawn and layer is not None and bool(compat.stroke_frames(gp, layer))
    switching = _switching_base(gp_name, gp_layer) if drawn else []
    reading = [m for m in live_motions_reading(gp_name, gp_layer) if m not in switching]

    def fresh(motions):
        return [(arm, name) for arm, name in motions if (arm.name, name) not in skip]
    return (rebake_motions(context, fresh(reading), report)
            + rebake_motions(context, fresh(switching), report, base_from=(gp_name, gp_layer)))


def rebake_layers(context, layers, report, drawn=False):
    """rebake_live for each (Grease Pencil object name, layer name) of `layers`, each motion baked
    once however many of its layers are listed; `drawn`: a stroke was drawn on them (rebake_live).
    Returns the (armature name, motion name) baked."""
    done = []
    for gp_name, layer in layers:
        done += rebake_live(context, gp_name, layer, report, skip=done, drawn=drawn)
    return done


def _scope_layers(context, scope):
    """[(Grease Pencil object name, layer name)] a Live Re-bake looks at: the active object's active
    layer (a stroke drawn), its every layer (points moved in edit mode), or every layer with a
    selected keyframe in any Grease Pencil object (keyframes slid in the Dope Sheet)."""
    if scope == 'KEYFRAMES':
        return [(obj.name, layer.name) for obj in bpy.data.objects if obj.type == 'GREASEPENCIL'
                for layer in obj.data.layers if any(f.select for f in layer.frames)]
    gp = context.active_object
    if gp is None or gp.type != 'GREASEPENCIL' or gp.data.layers.active is None:
        return []
    if scope == 'OBJECT':
        return [(gp.name, layer.name) for layer in gp.data.layers]
    return [(gp.name, gp.data.layers.active.name)]


class SPACETIME_SKETCH_OT_live_bake(bpy.types.Operator):
    """Bake again the live motions that read the Grease Pencil layers just changed (the second step
    of the Live macros)"""

    bl_idname = "spacetime_sketch.live_bake"
    bl_label = "Live Re-bake"
    bl_options = {'REGISTER', 'UNDO', 'INTERNAL'}

    scope: bpy.props.EnumProperty(
        name="Scope", default='LAYER',
        items=[('LAYER', "Active Layer", "The layer just drawn on"),
               ('OBJECT', "Object", "Every layer of the active Grease Pencil object (points moved)"),
               ('KEYFRAMES', "Selected Keyframes", "Every layer with a selected keyframe (keyframes slid)")])

    def execute(self, context):
        rebake_layers(context, _scope_layers(context, self.scope), self.report, drawn=self.scope == 'LAYER')
        return {'FINISHED'}


def _macro(idname, label, doc, first):
    """A Live macro class: operator `first`, then Live Re-bake (one undo step)."""
    return type(f"SPACETIME_SKETCH_OT_{idname}", (bpy.types.Macro,),
                {"bl_idname": f"spacetime_sketch.{idname}", "bl_label": label, "__doc__": doc,
                 "bl_options": {'REGISTER', 'UNDO'}, "first": first})


# (macro, its Live Re-bake's scope, [(keymap name, space type, key, ctrl, shift, the first step's properties)])
MACROS = [
    (_macro("draw_live", "Draw (Live)", "Draw a stroke, then bake again the live motions that read its layer "
            "(one undo step)", "GREASE_PENCIL_OT_brush_stroke"), 'LAYER',
     # (only the keymap whose poll needs a brush: in 4.3 as Debian ships it, with no brush assets,
     # the brush stroke would crash Blender from the Paint Mode keymap; Ctrl and Shift: the brush's
     # own variants, as the built-in items have them)
     [("Grease Pencil Brush Stroke", 'EMPTY', 'LEFTMOUSE', False, False, {}),
      ("Grease Pencil Brush Stroke", 'EMPTY', 'LEFTMOUSE', True, False, compat.BRUSH_TOGGLE('ERASE')),
      ("Grease Pencil Brush Stroke", 'EMPTY', 'LEFTMOUSE', False, True, compat.BRUSH_TOGGLE('SMOOTH')),
      ("Grease Pencil Brush Stroke", 'EMPTY', 'ERASER', False, False, compat.BRUSH_TOGGLE('ERASE'))]),
    (_macro("move_live", "Move (Live)", "Move the selected points, then bake again the live motions that read "
            "their object's layers (one undo step)", "TRANSFORM_OT_translate"), 'OBJECT',
     [("Grease Pencil Edit Mode", 'EMPTY', 'G', False, False, {})]),
    (_macro("rotate_live", "Rotate (Live)", "Rotate the selected points, then bake again the live motions that "
            "read their object's layers (one undo step)", "TRANSFORM_OT_rotate"), 'OBJECT',
     [("Grease Pencil Edit Mode", 'EMPTY', 'R', False, False, {})]),
    (_macro("scale_live", "Scale (Live)", "Scale the selected points, then bake again the live motions that read "
            "their object's layers (one undo step)", "TRANSFORM_OT_resize"), 'OBJECT',
     [("Grease Pencil Edit Mode", 'EMPTY', 'S', False, False, {})]),
    (_macro("slide_live", "Slide Keyframes (Live)", "Slide the selected keyframes in time, then bake again the live "
            "motions that read the layers of the selected Grease Pencil keyframes (one undo step)",
            "TRANSFORM_OT_transform"), 'KEYFRAMES',
     [("Dopesheet", 'DOPESHEET_EDITOR', 'G', False, False, {"mode": 'TIME_TRANSLATE'})]),
]
_keymap_items = []


def register():
    bpy.utils.register_class(SPACETIME_SKETCH_OT_live_bake)
    for macro, scope, _ in MACROS:
        bpy.utils.register_class(macro)
        macro.define(macro.first)
        macro.define("SPACETIME_SKETCH_OT_live_bake").properties.scope = scope
    keyconfigs = bpy.context.window_manager.keyconfigs
    addon = keyconfigs.addon if keyconfigs is not None else None
    if addon is None:  # (background mode: no keymaps, nothing is drawn by hand)
        return
    for macro, _, items in MACROS:
        for name, space, key, ctrl, shift, props in items:
            km = addon.keymaps.new(name=name, space_type=space, region_type='WINDOW')
            kmi = km.keymap_items.new(macro.bl_idname, key, 'PRESS', ctrl=ctrl, shift=shift)
            first = getattr(kmi.properties, macro.first, None)
            for prop, value in props.items():
                setattr(first, prop, value)
            _keymap_items.append((km, kmi))


def unregister():
    for km, kmi in _keymap_items:
        try:
            km.keymap_items.remove(kmi)
        except (ReferenceError, RuntimeError):
            pass
    _keymap_items.clear()
    for macro, _, _ in reversed(MACROS):
        bpy.utils.unregister_class(macro)
    bpy.utils.unregister_class(SPACETIME_SKETCH_OT_live_bake)
