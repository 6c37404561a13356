"""Scene builders and measurements for the Blender tests (test code, not shipped)."""

import hashlib
import importlib
import json
import os
import subprocess
import sys

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

SOURCE = os.environ["STS_SOURCE_DIR"]
STROKES = os.path.join(SOURCE, "tests", "data", "strokes")
EXTENSION = "bl_ext.user_default.spacetime_sketch"


def addon(module=""):
    """A module of the installed extension (never the source tree)."""
    return importlib.import_module(EXTENSION + ("." + module if module else ""))


def bake(stroke, armature, from_bone, to_bone, **kw):
    """A bake as the command line's `bake` makes it: a new motion of the armature (replacing one of
    the same name) whose base is the stroke's active layer, stored and baked. Returns the summary.
    Without frames or range_mode the motion bakes over the scene's range (the tests that check a
    motion as long as its drawing say so)."""
    if "frames" not in kw and "range_mode" not in kw:
        kw["range_mode"] = "scene"
    return addon("operations").bake_new(bpy.context, stroke, armature, from_bone, to_bone, replace_existing=True, **kw)


def panel_bake(gp, arm, from_bone, to_bone, **settings):
    """A bake as the panel makes it: the draft filled, New Motion, the motion's settings set, Bake.
    Returns the operator's result."""
    s = bpy.context.scene.spacetime_sketch
    s.stroke, s.armature, s.from_bone, s.to_bone = gp, arm, from_bone, to_bone
    for m in list(arm.spacetime_sketch.motions):  # a fresh motion each time
        arm.spacetime_sketch.motions.remove(0)
    assert bpy.ops.spacetime_sketch.new_motion() == {'FINISHED'}
    motion = arm.spacetime_sketch.motions[arm.spacetime_sketch.active_motion]
    motion.range_mode = "scene"  # (unless the settings say otherwise)
    for key, value in settings.items():
        setattr(motion, key, value)
    return bpy.ops.spacetime_sketch.bake()


def run_command(blend, *args):
    """`blender -b blend --command spacetime_sketch ARGS` in a separate process, as a render farm runs it."""
    cmd = [bpy.app.binary_path, "-b", blend, "--command", "spacetime_sketch", *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=os.environ.copy())
    if r.returncode < 0 and "Unhandled SIGBUS caught" in r.stderr:
        # Blender's own handler for a bus error outside any mapped .blend (a mapped library's page
        # lost under the loaded clean-machine CI, seen once in 4.3 before our code ran): said and run
        # again once; a crash of ours crashes twice and fails.
        print(f"run_command: Blender died of SIGBUS before printing anything ({r.stdout!r}); running it again once",
              file=sys.stderr)
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=os.environ.copy())
    return r


def digest(path):
    """SHA-256 of a file's bytes: to show a file was left untouched."""
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def tmp_dir():
    path = os.environ.get("STS_TEST_TMP") or os.path.join(bpy.app.tempdir, "sts")
    os.makedirs(path, exist_ok=True)
    return path


def new_scene():
    """An empty scene; the user preferences (and so the enabled extension) stay as they are."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 48
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    return scene


def gp_collection():
    return bpy.data.grease_pencils_v3 if bpy.app.version < (5, 0, 0) else bpy.data.grease_pencils


def add_stroke(name, points_ws, delta_time=None, frame=1):
    """A Grease Pencil v3 object holding one stroke (world = layer space)."""
    data = gp_collection().new(name)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    layer = data.layers.new("Lines")
    drawing = layer.frames.new(frame).drawing
    points_ws = np.asarray(points_ws, dtype=np.float32)
    drawing.add_strokes([len(points_ws)])
    drawing.attributes["position"].data.foreach_set("vector", points_ws.ravel())
    if delta_time is not None:
        attr = drawing.attributes.new("delta_time", 'FLOAT', 'POINT')
        attr.data.foreach_set("value", np.asarray(delta_time, dtype=np.float32))
    return obj


def recorded_stroke(name):
    """A real pen stroke recorded in Blender's GUI: (points N x 3 in the plane x = 0, delta_time)."""
    with open(os.path.join(STROKES, name + ".json")) as f:
        data = json.load(f)
    return np.array(data["position"]), np.array(data["delta_time"])


def add_chain(name, heads, connected=True, roll=0.0, location=(0, 0, 0), gap=(0.0, 0.0, 0.0)):
    """An armature with one chain of bones b0..b{n-1} through the given armature-space points.
    Unconnected chains may have a gap: each child's head is moved by `gap` off its parent's tail."""
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    obj.location = location
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    previous = None
    for i in range(len(heads) - 1):
        bone = arm.edit_bones.new(f"b{i}")
        bone.head, bone.tail, bone.roll = heads[i], heads[i + 1], roll
        if i > 0 and not connected:
            bone.head = Vector(heads[i]) + Vector(gap)
        if previous is not None:
            bone.parent = previous
            bone.use_connect = connected
        previous = bone
    bpy.ops.object.mode_set(mode='OBJECT')
    return obj


def pose_mode_with(arm, names, active=None):
    """Pose mode on armature object `arm` with the bones `names` selected and bone `active` the active
    one (None: no active bone)."""
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode='POSE')
    for pose_bone in arm.pose.bones:
        # Selection lives on the pose bone in 5.0+, on the bone before.
        holder = pose_bone if hasattr(pose_bone, "select") else pose_bone.bone
        holder.select = pose_bone.name in names
    arm.data.bones.active = arm.data.bones[active] if active else None


def add_camera(name="Camera", orthographic=False, location=(20, 0, 0), rotation=(np.pi / 2, 0, np.pi / 2),
               ortho_scale=20.0):
    """A camera looking at the plane x = 0 from +X by default (screen right = +Y, up = +Z)."""
    cam = bpy.data.cameras.new(name)
    cam.type = 'ORTHO' if orthographic else 'PERSP'
    cam.ortho_scale = ortho_scale
    obj = bpy.data.objects.new(name, cam)
    obj.location, obj.rotation_euler = location, rotation
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj
    return obj


def to_pixels(scene, camera, points_ws):
    """World points to pixel coordinates of the camera's image (Blender's own projection)."""
    rx = scene.render.resolution_x * scene.render.pixel_aspect_x
    ry = scene.render.resolution_y * scene.render.pixel_aspect_y
    out = np.empty((len(points_ws), 2))
    for k, p in enumerate(points_ws):
        v = world_to_camera_view(scene, camera, Vector(p))
        out[k] = v.x * rx, v.y * ry
    return out


def evaluated_joints_ws(scene, arm, chain, frame):
    """Blender's own evaluation of the chain at a frame (a float: between frames, as F-curves give
    it): heads of the bones and the tip's tail."""
    whole = int(np.floor(frame))
    scene.frame_set(whole, subframe=float(frame) - whole)
    m = arm.matrix_world
    bones = [arm.pose.bones[n] for n in chain]
    return np.array([m @ b.head for b in bones] + [m @ bones[-1].tail])


def polyline_at(points, u, x):
    """c(x) of a polyline with parameters u (piecewise linear)."""
    return np.array([np.interp(x, u, points[:, k]) for k in range(points.shape[1])]).T


def all_keys(obj):
    """{(data_path, index): float64 array of (frame, value, handles...)} of the object's action."""
    anim = obj.animation_data
    if anim is None or anim.action is None:
        return {}
    action = anim.action
    if bpy.app.version >= (4, 4, 0):
        from bpy_extras import anim_utils
        bag = anim_utils.action_get_channelbag_for_slot(action, anim.action_slot)
        fcurves = bag.fcurves if bag is not None else []
    else:
        fcurves = action.fcurves
    out = {}
    for fc in fcurves:
        n = len(fc.keyframe_points)
        columns = []
        for prop in ("co", "handle_left", "handle_right"):
            values = np.empty(2 * n, np.float32)
            fc.keyframe_points.foreach_get(prop, values)
            columns.append(values.reshape(n, 2))
        interpolation = np.empty(n, np.int32)  # (an enum: its index)
        fc.keyframe_points.foreach_get("interpolation", interpolation)
        columns.append(interpolation.reshape(n, 1).astype(np.float32))
        # (frame, value, left handle's frame and value, right handle's, interpolation)
        out[(fc.data_path, fc.array_index)] = np.hstack(columns)
    return out


def add_key_lines(name, lines, frames):
    """A Grease Pencil v3 object with one stroke (points N x 3, world = layer space) per keyframe."""
    data = gp_collection().new(name)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    layer = data.layers.new("Keys")
    for frame, points in zip(frames, lines):
        drawing = layer.frames.new(frame).drawing
        points = np.asarray(points, dtype=np.float32)
        drawing.add_strokes([len(points)])
        drawing.attributes["position"].data.foreach_set("vector", points.ravel())
    return obj


def bone_lengths_ws(scene, arm, chain, frame):
    """Blender's evaluated 3D length of each chain bone at a frame (world space)."""
    joints = evaluated_joints_ws(scene, arm, chain, frame)
    m = arm.matrix_world
    tails = np.array([m @ arm.pose.bones[n].tail for n in chain])
    return np.linalg.norm(tails - joints[:-1], axis=1)
