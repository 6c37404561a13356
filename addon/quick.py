# SPDX-License-Identifier: GPL-3.0-or-later
"""Quick Start (issue 14, point 2): from a rig to a first motion without filling a form.

One operator takes the body line (body_line.py: the two selected bones, else the longest chain down
from the one selected, else the rig's spine, else its longest chain of shown bones), the camera (the
scene's, else one made from the current view, and said so), makes a Grease Pencil object with one
layer per role, stores a Live motion whose base is the Path layer, looks through the camera with
Grease Pencil drawing facing it, and switches to draw mode on the Path layer: the first stroke drawn
there is baked as the motion (live.py).
"""

import bpy
from mathutils import Matrix

from . import compat, store
from . import motion as M
from .errors import BakeError

# The Grease Pencil layers by role. The base is read from Path (a space-time curve) or Keys (key
# lines): drawing on the other one of the two makes it the base (live.py).
ROLES = ("Path", "Keys", "Over-sketch", "Wave", "Secondary")
BASE_ROLES = {"Path": "curve", "Keys": "keys"}


def bone_facts(arm):
    """{bone name: body_line.Bone} of armature object `arm`: what Quick Start's pick reads."""
    from .body_line import Bone
    return {pb.name: Bone(parent=pb.parent.name if pb.parent is not None else None, length=pb.bone.length,
                          shown=compat.bone_shown(pb), connected=pb.bone.use_connect,
                          rigify_type=compat.rigify_type(pb))
            for pb in arm.pose.bones}


def _drivable_spine(arm):
    """body_line.pick's `drivable` on armature object `arm`: the spine named by its controls (the
    first and last segments' carriers) when the bake solves it as a spine (spine.py); by its deform
    bones when it has the structure but the rig as it stands is refused (the bake then says why);
    None when it is no spine the bake can drive with a space-time curve."""
    def drivable(first, last):
        from . import spine
        try:
            line = spine.resolve(arm, first, last)
        except BakeError:
            return first, last
        if line is None:
            return None
        return line.segment_controls[0], line.segment_controls[-1]
    return drivable


def body_line(arm, selected=(), active=None):
    """Quick Start's body line on armature object `arm` (a body_line.Pick): two selected bones give
    the line between them, one the longest chain down from it; otherwise the rig's spine (a Rigify
    metarig's from the tail's tip to the head, a generated rig's torso spine), else the longest chain
    by length among the shown bones. `selected`: pose bones (or names); `active`: the active pose bone
    (counted only when selected)."""
    from .body_line import pick
    names = [getattr(b, "name", b) for b in selected]
    active_name = getattr(active, "name", active) if active is not None else None
    return pick(bone_facts(arm), names, active_name, drivable=_drivable_spine(arm))


def camera_from_view(context, region_3d, name="Sketch Camera"):
    """A camera object where the 3D view looks from (view space: the camera's own), with its field
    across the view's wider side; returns it. Perspective and orthographic views alike."""
    view_to_world = region_3d.view_matrix.inverted()
    window = region_3d.window_matrix  # view -> clip: [0][0] = 1 / tan(half the field across x)
    data = bpy.data.cameras.new(name)
    data.sensor_fit = 'AUTO'  # (the sensor's width spans the render's wider side)
    data.sensor_width = 36.0
    across = min(window[0][0], window[1][1])  # (the wider side's: its field is the larger)
    if region_3d.is_perspective:
        data.lens = 0.5 * data.sensor_width * across
    else:
        # An orthographic view sees both sides of its pivot (where its view matrix puts the eye): the
        # camera backs off along its axis (which an orthographic projection does not see) to see them.
        data.type = 'ORTHO'
        data.ortho_scale = 2.0 / across
        view_to_world = view_to_world @ Matrix.Translation((0.0, 0.0, 2.0 * region_3d.view_distance + 10.0))
    data.clip_end = max(data.clip_end, 8.0 * region_3d.view_distance + 100.0)
    cam = bpy.data.objects.new(name, data)
    cam.matrix_world = Matrix(view_to_world)
    context.scene.collection.objects.link(cam)
    return cam


def new_sketch(context, arm, origin_ws, frame):
    """A Grease Pencil object for the armature's strokes: its origin at `origin_ws` (world; strokes
    drawn facing the view lie on a plane through it), one layer per role, a keyframe at `frame` on
    the base roles' layers, a plain black stroke material. Returns it."""
    name = M.unique_name(f"{arm.name} Sketch", set(bpy.data.objects.keys()))
    gp = bpy.data.objects.new(name, compat.new_grease_pencil_data(name))
    gp.location = origin_ws
    context.scene.collection.objects.link(gp)
    for role in ROLES:
        layer, _ = compat.ensure_layer(gp, role)
        if role in BASE_ROLES:
            compat.ensure_keyframe(layer, frame)
    material = bpy.data.materials.new(f"{name} Stroke")
    bpy.data.materials.create_gpencil_data(material)
    material.grease_pencil.color = (0.02, 0.02, 0.02, 1.0)
    gp.data.materials.append(material)
    gp.data.layers.active = compat.find_layer(gp, "Path")
    return gp


def quick_start(context, arm, selected=(), active=None, region_3d=None):
    """Quick Start on armature object `arm` (everything but the view and the mode: see the
    operator). Returns (motion name, Grease Pencil object, what was done: a list of phrases)."""
    if arm is None or arm.type != 'ARMATURE':
        raise BakeError("select an armature first (Quick Start animates the active armature)")
    store.read(arm)  # the motions already there must be readable before one is added
    line = body_line(arm, selected, active)
    first, last = line.first, line.last
    done = [line.phrase()]
    scene = context.scene
    cam = scene.camera
    if cam is None:
        if region_3d is None:
            raise BakeError(f"scene {scene.name!r} has no camera and there is no 3D view to make one from: "
                            "add a camera")
        cam = camera_from_view(context, region_3d)
        scene.camera = cam
        done.append(f"made camera {cam.name!r} from the view (the scene had none)")
    elif cam.type != 'CAMERA':
        raise BakeError(f"the scene's camera {cam.name!r} is not a camera object")
    # Strokes drawn facing the camera through the body: the plane through the line's first joint.
    origin_ws = arm.matrix_world @ arm.data.bones[first].head_local
    gp = new_sketch(context, arm, origin_ws, scene.frame_current)
    done.append(f"Grease Pencil {gp.name!r} with layers {', '.join(ROLES)}")
    from . import framing
    small = framing.advice(scene, cam, framing.line_points_ws(arm, first, last))  # (too small to draw on?)
    if small is not None:
        done.append(small)
    name = M.unique_name(M.default_name(first, last), set(store.names(arm)))
    settings = M.Settings(lines=BASE_ROLES["Path"])
    motion = M.new_motion(name, first, last, gp.name, "Path", scene.frame_current, camera=cam.name,
                          settings=settings, start=scene.frame_current)
    index = store.write(arm, M.as_stored(motion))
    arm.spacetime_sketch.active_motion = index
    item = arm.spacetime_sketch.motions[name]
    item.live = True
    item.fit_scene = True  # (it plays as drawn: the scene's range follows it, operations.scene_follows)
    scene.spacetime_sketch.armature = arm
    return name, gp, done


class SPACETIME_SKETCH_OT_quick_start(bpy.types.Operator):
    """A first motion without filling a form: the two selected bones (or the longest chain from the \
selected one; with none, the rig's spine or its longest chain), the scene's camera (or one made from the view), \
a Grease Pencil object with a layer per role, Live on, and draw mode on its Path layer: draw the motion"""

    bl_idname = "spacetime_sketch.quick_start"
    bl_label = "Quick Start"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        from .ops import panel_armature
        return panel_armature(context) is not None and context.mode in {'OBJECT', 'POSE'}

    def execute(self, context):
        from .ops import _view3d, draw_mode_on, look_through
        arm = context.active_object if context.active_object is not None \
            and context.active_object.type == 'ARMATURE' else context.scene.spacetime_sketch.armature
        # (a hidden or unselected active bone is no choice: body_line counts it only when selected)
        selected = [b for b in (getattr(context, "selected_pose_bones", None) or [])
                    if b.id_data == arm and compat.bone_shown(b)]
        active = getattr(context, "active_pose_bone", None) if context.mode == 'POSE' else None
        if active is not None and active.id_data != arm:
            active = None
        space = _view3d(context)
        try:
            name, gp, done = quick_start(context, arm, selected, active,
                                         space.region_3d if space is not None else None)
        except BakeError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        done.append(look_through(context, context.scene.camera))
        draw_mode_on(context, gp)
        if compat.ensure_draw_brush(context):
            done.append("made a Pen brush (this Blender has none)")
        self.report({'INFO'}, f"Quick Start: motion {name!r} (Live): " + "; ".join(done)
                    + ". Draw the motion on layer 'Path'")
        return {'FINISHED'}


def _pose_menu(self, context):
    self.layout.separator()
    self.layout.operator(SPACETIME_SKETCH_OT_quick_start.bl_idname, icon='GREASEPENCIL')


def register():
    bpy.utils.register_class(SPACETIME_SKETCH_OT_quick_start)
    bpy.types.VIEW3D_MT_pose.append(_pose_menu)


def unregister():
    bpy.types.VIEW3D_MT_pose.remove(_pose_menu)
    bpy.utils.unregister_class(SPACETIME_SKETCH_OT_quick_start)
