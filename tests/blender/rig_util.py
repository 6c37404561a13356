"""Scene builders and measurements for the rig-matching tests (test code, not shipped).

Rigs: Rigify's metarigs (shark, wolf, cat, bird, as shipped with Blender) and procedural armatures
(object transforms with non-uniform scale under a rotated parent, rolls, inherit settings, a pinned
root, a single bone). Cameras fitted to a rig, still or moving; strokes fitted to a rig, in the view
plane or in a tilted plane. Measurements read Blender's own evaluation in bulk (foreach_get).

Spaces: _as armature space, _ws world, _cs camera space, _vp view plane (perspective: x/-z, y/-z of
the camera-space point; orthographic: x, y; the camera's matrix_world normalised, as the core does).
"""

import addon_utils
import bpy
import numpy as np
import pytest
from mathutils import Euler, Matrix, Vector

import blender_util as U

# --- Rigify's metarigs -----------------------------------------------------------------------------

METARIG_KINDS = ("shark", "wolf", "cat", "bird")


def enable_rigify():
    """Enables the Rigify add-on shipped with this Blender (found by name, whatever its package)."""
    names = [m.__name__ for m in addon_utils.modules() if m.__name__.split(".")[-1] == "rigify"]
    if not names:
        raise RuntimeError("this Blender ships no Rigify add-on")
    name = names[0]
    if not addon_utils.check(name)[1]:
        bpy.ops.preferences.addon_enable(module=name)
    return name


def add_metarig(kind, location=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1)):
    """Rigify's `kind` metarig, added by its own operator, then given an object transform."""
    enable_rigify()
    operator = getattr(bpy.ops.object, f"armature_{kind}_metarig_add")
    before = set(bpy.data.objects)
    assert operator() == {'FINISHED'}, kind
    (obj,) = set(bpy.data.objects) - before
    obj.name = kind.capitalize()
    obj.location, obj.rotation_euler, obj.scale = location, rotation, scale
    bpy.context.view_layer.update()
    return obj


# The body lines chosen on the metarigs: root and tip are the line's two end bones, `chain` the
# bones in line order from the root's end, `ancestor` where the solve starts (the common ancestor;
# for a plain chain the root). `tree`: each chain bone's (parent, use_connect) as shipped, and how
# its head sits at rest: "parent_tail" / "parent_head" on that end of its parent, "gap" elsewhere,
# "root" without parent. `gapless`: consecutive bones of the line touch at rest.
METARIG_LINES = {
    # Tail tip to head through spine.003, the root bone: the tail chain spine.002..spine hangs off
    # spine.003's head and points backwards, the head chain spine.008..spine.007 off its tail.
    "shark": dict(
        rig="shark", root="spine", tip="spine.007", ancestor="spine.003", gapless=True,
        chain=["spine", "spine.001", "spine.002", "spine.003", "spine.008", "spine.004", "spine.005",
               "spine.006", "spine.007"],
        tree={"spine.003": (None, False, "root"), "spine.002": ("spine.003", False, "parent_head"),
              "spine.001": ("spine.002", True, "parent_tail"), "spine": ("spine.001", True, "parent_tail"),
              "spine.008": ("spine.003", True, "parent_tail"), "spine.004": ("spine.008", True, "parent_tail"),
              "spine.005": ("spine.004", True, "parent_tail"), "spine.006": ("spine.005", False, "parent_tail"),
              "spine.007": ("spine.006", True, "parent_tail")}),
    # The same on the wolf, through its pelvis spine.004 (12 bones, short neck bones).
    "wolf-spine": dict(
        rig="wolf", root="spine", tip="spine.011", ancestor="spine.004", gapless=True,
        chain=["spine", "spine.001", "spine.002", "spine.003", "spine.004", "spine.005", "spine.006",
               "spine.007", "spine.008", "spine.009", "spine.010", "spine.011"],
        tree={"spine.004": (None, False, "root"), "spine.003": ("spine.004", False, "parent_head"),
              "spine.002": ("spine.003", True, "parent_tail"), "spine.001": ("spine.002", True, "parent_tail"),
              "spine": ("spine.001", True, "parent_tail"), "spine.005": ("spine.004", True, "parent_tail"),
              "spine.006": ("spine.005", True, "parent_tail"), "spine.007": ("spine.006", True, "parent_tail"),
              "spine.008": ("spine.007", True, "parent_tail"), "spine.009": ("spine.008", False, "parent_tail"),
              "spine.010": ("spine.009", True, "parent_tail"), "spine.011": ("spine.010", True, "parent_tail")}),
    # A hind leg: thigh.L hangs off spine.005 away from its ends (a parent outside the line).
    "wolf-leg": dict(
        rig="wolf", root="thigh.L", tip="toe.L", ancestor="thigh.L", gapless=True,
        chain=["thigh.L", "shin.L", "foot.L", "toe.L"],
        tree={"thigh.L": ("spine.005", False, "gap"), "shin.L": ("thigh.L", True, "parent_tail"),
              "foot.L": ("shin.L", True, "parent_tail"), "toe.L": ("foot.L", True, "parent_tail")}),
    # Spine to head of the cat: bones from 0.013 to 0.106 long; spine.004 not connected.
    "cat-spine": dict(
        rig="cat", root="spine", tip="spine.006", ancestor="spine", gapless=True,
        chain=["spine", "spine.001", "spine.002", "spine.003", "spine.004", "spine.005", "spine.006"],
        tree={"spine": (None, False, "root"), "spine.001": ("spine", True, "parent_tail"),
              "spine.002": ("spine.001", True, "parent_tail"), "spine.003": ("spine.002", True, "parent_tail"),
              "spine.004": ("spine.003", False, "parent_tail"), "spine.005": ("spine.004", True, "parent_tail"),
              "spine.006": ("spine.005", True, "parent_tail")}),
    # The bird's left wing from its shoulder: Wing.L starts 0.016 away from the shoulder's tail.
    "bird-wing": dict(
        rig="bird", root="shoulder.L", tip="Wing.002.L", ancestor="shoulder.L", gapless=False,
        chain=["shoulder.L", "Wing.L", "Wing.001.L", "Wing.002.L"],
        tree={"shoulder.L": ("spine.005", False, "gap"), "Wing.L": ("shoulder.L", False, "gap"),
              "Wing.001.L": ("Wing.L", True, "parent_tail"), "Wing.002.L": ("Wing.001.L", True, "parent_tail")}),
}


# --- The tree and the line, computed here independently of the add-on ------------------------------

def ancestors(bones, name):
    """[name, its parent, ..., the top bone]."""
    out = []
    bone = bones[name]
    while bone is not None:
        out.append(bone.name)
        bone = bone.parent
    return out


def line_bones(bones, root, tip):
    """The body line's bones in line order from root to tip through their common ancestor, and that
    ancestor's index in it."""
    up_root, up_tip = ancestors(bones, root), ancestors(bones, tip)
    common = next(b for b in up_root if b in up_tip)
    chain = up_root[:up_root.index(common) + 1] + list(reversed(up_tip[:up_tip.index(common)]))
    return chain, up_root.index(common)


def bystander(bones, chain):
    """A bone off the line whose keys cannot move the line: neither on it nor above any of its bones."""
    above = set()
    for name in chain:
        above.update(ancestors(bones, name))
    return next(b.name for b in bones if b.name not in above)


def head_placement(bone, eps):
    """How a bone's head sits at rest: "root", "parent_tail", "parent_head" or "gap"."""
    if bone.parent is None:
        return "root"
    if (bone.head_local - bone.parent.tail_local).length < eps:
        return "parent_tail"
    if (bone.head_local - bone.parent.head_local).length < eps:
        return "parent_head"
    return "gap"


def line_gaps(bones, chain, ancestor_index):
    """At rest, the distance between consecutive bones of the line where they should touch: before
    the ancestor a bone's head and the next one's tail (the ancestor's head for the last of them),
    from the ancestor on a bone's tail and the next one's head."""
    gaps = []
    for k in range(len(chain) - 1):
        b, n = bones[chain[k]], bones[chain[k + 1]]
        if k < ancestor_index:
            gaps.append((b.head_local - (n.head_local if k + 1 == ancestor_index else n.tail_local)).length)
        else:
            gaps.append((b.tail_local - n.head_local).length)
    return np.array(gaps)


def gapless_rest_joints_as(bones, chain, ancestor_index):
    """The rest joints of a line whose consecutive bones touch: the root's far end, the points where
    consecutive bones touch, the tip's far end (armature space). Bones before the ancestor point
    towards the root's end (their tails are outward), the others towards the tip's end."""
    pts = []
    for k, name in enumerate(chain):
        b = bones[name]
        near, far = (b.tail_local, b.head_local) if k < ancestor_index else (b.head_local, b.tail_local)
        if k == 0:
            pts.append(near)
        pts.append(far)
    return np.array(pts, dtype=np.float64)


def bone_end_as(bones, joint_bones):
    """Rest positions (armature space) of (bone, "head"|"tail") pairs."""
    return np.array([bones[b].head_local if end == "head" else bones[b].tail_local for b, end in joint_bones],
                    dtype=np.float64)


# --- Procedural armatures --------------------------------------------------------------------------

def add_armature(name, bones, location=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1), parent=None):
    """An armature from a list of bone dicts: name, head, tail, and optionally roll, parent, connect,
    inherit_rotation, inherit_scale (armature space)."""
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(obj)
    obj.location, obj.rotation_euler, obj.scale = location, rotation, scale
    if parent is not None:
        obj.parent = parent
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    for spec in bones:
        eb = arm.edit_bones.new(spec["name"])
        eb.head, eb.tail, eb.roll = spec["head"], spec["tail"], spec.get("roll", 0.0)
        if spec.get("parent"):
            eb.parent = arm.edit_bones[spec["parent"]]
            eb.use_connect = spec.get("connect", False)
        eb.use_inherit_rotation = spec.get("inherit_rotation", True)
        eb.inherit_scale = spec.get("inherit_scale", 'FULL')
    bpy.ops.object.mode_set(mode='OBJECT')
    bpy.context.view_layer.update()
    return obj


def add_empty(name, location, rotation):
    obj = bpy.data.objects.new(name, None)
    bpy.context.scene.collection.objects.link(obj)
    obj.location, obj.rotation_euler = location, rotation
    return obj


def chain_specs(heads, rolls, per_bone=None):
    """Bone dicts b0..b{n-1} through the heads, each the parent of the next, connected unless said;
    per_bone: {bone index: {key: value}} overrides (e.g. connect=False, gap=(x, y, z))."""
    per_bone = per_bone or {}
    specs = []
    for i in range(len(heads) - 1):
        spec = dict(name=f"b{i}", head=Vector(heads[i]), tail=Vector(heads[i + 1]), roll=rolls[i],
                    parent=f"b{i - 1}" if i else None, connect=i > 0)
        spec.update(per_bone.get(i, {}))
        if "gap" in spec:
            spec["head"] = spec["head"] + Vector(spec.pop("gap"))
        specs.append(spec)
    return specs


def add_zigzag(name="Zigzag"):
    """5 connected bones zigzagging in 3D with rolls up to 3.1, under an object with location,
    rotation and non-uniform scale, parented to a rotated, moved empty; a tip child and a loose bone."""
    heads = [(0, 0, 0), (0.2, 0.9, 0.3), (-0.1, 1.7, 0.1), (0.3, 2.6, 0.5), (0.1, 3.3, 0.2), (0.4, 4.0, 0.6)]
    specs = chain_specs(heads, [0.0, 0.7, -1.2, 2.5, 3.1])
    specs += [dict(name="tip_child", head=Vector(heads[-1]), tail=Vector((0.4, 4.3, 1.0)), roll=0.4,
                   parent="b4", connect=True),
              dict(name="loose", head=Vector((2, 0, 0)), tail=Vector((2, 0.5, 0)), roll=0.0)]
    empty = add_empty(name + "Parent", (1.0, -2.0, 0.5), (0.3, -0.2, 0.7))
    return add_armature(name, specs, location=(0.5, 0.2, -0.3), rotation=(0.2, 0.4, -0.3),
                        scale=(1.0, 1.6, 0.7), parent=empty)


def add_inherit_rig(name="Inherit"):
    """6 bones; b2 does not inherit rotation, b3 (not connected, with a gap) inherits scale ALIGNED,
    b4 AVERAGE; uniformly scaled object under a rotated empty."""
    heads = [(0, 0, 0), (0.1, 0.8, 0.1), (0.0, 1.5, 0.3), (-0.2, 2.1, 0.2), (-0.1, 2.9, 0.0), (0.2, 3.5, -0.1),
             (0.3, 4.2, 0.1)]
    specs = chain_specs(heads, [0.3, -0.5, 1.9, -2.8, 0.0, 1.2],
                        {2: dict(inherit_rotation=False),
                         3: dict(connect=False, gap=(0.05, 0.1, 0.08), inherit_scale='ALIGNED'),
                         4: dict(inherit_scale='AVERAGE')})
    specs.append(dict(name="loose", head=Vector((-2, 0, 0)), tail=Vector((-2, 0.5, 0))))
    empty = add_empty(name + "Parent", (0.0, 1.0, -0.5), (-0.4, 0.2, 1.1))
    return add_armature(name, specs, location=(0.3, -0.4, 0.2), rotation=(0.1, -0.3, 0.6),
                        scale=(1.3, 1.3, 1.3), parent=empty)


def add_single(name="Single"):
    """One bone with a roll, and a loose one; rotated, moved object."""
    specs = [dict(name="b0", head=Vector((0, 0, 0)), tail=Vector((0, 1.5, 0.4)), roll=0.9),
             dict(name="loose", head=Vector((1, 0, 0)), tail=Vector((1, 0.5, 0)))]
    return add_armature(name, specs, location=(0.2, 0.5, 1.0), rotation=(0.5, 0.1, -0.8))


def add_pinned(name="Pinned"):
    """base (outside the line, posed) then c0..c2 with c0 connected to base: the line's root is pinned
    at base's posed tail."""
    specs = [dict(name="base", head=Vector((0, 0, 0)), tail=Vector((0, 0, 1.0)), roll=0.2)]
    heads = [(0, 0, 1.0), (0, 0.8, 1.3), (0.1, 1.6, 1.2), (0.0, 2.3, 1.5)]
    for i in range(3):
        specs.append(dict(name=f"c{i}", head=Vector(heads[i]), tail=Vector(heads[i + 1]), roll=[0.5, -1.0, 2.0][i],
                          parent="base" if i == 0 else f"c{i - 1}", connect=True))
    specs.append(dict(name="loose", head=Vector((1, 0, 0)), tail=Vector((1, 0.5, 0))))
    obj = add_armature(name, specs, location=(0.0, 0.3, -0.2), rotation=(0.0, 0.0, 0.4))
    base = obj.pose.bones["base"]
    base.rotation_mode = 'QUATERNION'
    base.rotation_quaternion = Euler((0.45, 0.0, -0.3)).to_quaternion()
    bpy.context.view_layer.update()
    return obj


# --- Cameras and strokes fitted to a line ----------------------------------------------------------

def rest_line_ws(obj, rest_joints_as):
    m = np.array(obj.matrix_world, dtype=np.float64)
    return rest_joints_as @ m[:3, :3].T + m[:3, 3]


def look_at_matrix(eye_ws, view_dir_ws, up_ws=(0, 0, 1)):
    """A camera matrix at eye looking along view_dir (the camera's -Z), its up towards up_ws."""
    rot = Vector(view_dir_ws).to_track_quat('-Z', 'Y')
    if abs(Vector(view_dir_ws).normalized().dot(Vector(up_ws).normalized())) < 0.99:
        back = -Vector(view_dir_ws).normalized()
        right = Vector(up_ws).cross(back).normalized()
        up = back.cross(right)
        rot = Matrix((right, up, back)).transposed().to_quaternion()
    return Matrix.Translation(eye_ws) @ rot.to_matrix().to_4x4()


def view_direction(line_ws, hint_ws, tilt=0.3):
    """A view direction across the line (perpendicular to its main direction and to hint_ws), tilted
    towards the line by `tilt` so the line has depth."""
    a = line_ws[-1] - line_ws[0]
    a /= np.linalg.norm(a)
    d = np.cross(a, np.asarray(hint_ws, dtype=np.float64))
    d /= np.linalg.norm(d)
    d = d + tilt * a
    return d / np.linalg.norm(d)


def add_fitted_camera(line_ws, view_dir_ws, orthographic, moving=False, frames=(1, 48), up_ws=(0, 0, 1)):
    """A camera looking along view_dir at the line's centre from 3 line lengths away; moving: keyed
    at the scene's first and last frames, the end pose shifted sideways by 0.3 line lengths and
    turned 8 degrees about its up axis and 5 about its right axis."""
    length = float(np.linalg.norm(np.diff(line_ws, axis=0), axis=1).sum())
    centre = line_ws.mean(axis=0)
    eye = centre - 3.0 * length * np.asarray(view_dir_ws)
    cam = U.add_camera(orthographic=orthographic, ortho_scale=3.0 * length)
    cam.matrix_world = look_at_matrix(Vector(eye), Vector(view_dir_ws), up_ws)
    if moving:
        start = cam.matrix_world.copy()
        cam.keyframe_insert("location", frame=frames[0])
        cam.keyframe_insert("rotation_euler", frame=frames[0])
        right, up = start.col[0].xyz, start.col[1].xyz
        turn = Matrix.Rotation(np.radians(8.0), 4, up) @ Matrix.Rotation(np.radians(5.0), 4, right)
        end = Matrix.Translation(start.translation + 0.3 * length * right) @ turn @ start.to_3x3().to_4x4()
        cam.matrix_world = end
        cam.keyframe_insert("location", frame=frames[1])
        cam.keyframe_insert("rotation_euler", frame=frames[1])
        bpy.context.scene.frame_set(frames[0])
    bpy.context.view_layer.update()
    return cam


def stroke_shape(name):
    """A 2D stroke shape (N x 2: right, up) and its delta_time or None. Recorded strokes (drawn in the
    Right view: right = +Y, up = +Z) or synthetic ones: "wave" (1.5 periods of a sine)."""
    if name == "wave":
        x = np.linspace(0.0, 1.0, 61)
        return np.column_stack([x, 0.12 * np.sin(3 * np.pi * x)]), None
    points, delta_time = U.recorded_stroke(name)
    return points[:, 1:3].astype(np.float64), delta_time


def fitted_stroke_ws(cam, line_ws, shape, width_factor=2.5, tilt=0.0):
    """The 2D shape laid out in world space in front of the camera (its first frame's pose), centred
    on the line, as wide as width_factor line lengths; tilt turns the stroke's plane about the
    camera's right axis by that angle (radians) away from the view plane."""
    m = cam.matrix_world.normalized()
    right, up, back = (np.array(m.col[k].xyz) for k in range(3))
    up_tilted = np.cos(tilt) * up + np.sin(tilt) * back
    centred = shape - 0.5 * (shape.min(axis=0) + shape.max(axis=0))
    width = np.ptp(shape, axis=0).max()
    length = np.linalg.norm(np.diff(line_ws, axis=0), axis=1).sum()
    k = width_factor * length / width
    return line_ws.mean(axis=0) + k * (centred[:, :1] * right + centred[:, 1:2] * up_tilted)


# --- Projection, as the core does ------------------------------------------------------------------

def camera_matrix(cam):
    return np.array(cam.matrix_world.normalized(), dtype=np.float64)


def to_view_plane(world_from_camera, points_ws, orthographic):
    """World points (N x 3) into the view plane (N x 2) of a camera matrix (scale removed)."""
    inv = np.linalg.inv(world_from_camera)
    p_cs = points_ws @ inv[:3, :3].T + inv[:3, 3]
    return p_cs[:, :2].copy() if orthographic else p_cs[:, :2] / -p_cs[:, 2:3]


def view_ray_ws(world_from_camera, target_vp, orthographic):
    """The viewing ray through a view-plane point: origin and unit direction, world space."""
    r, o = world_from_camera[:3, :3], world_from_camera[:3, 3]
    if orthographic:
        return o + r @ np.array([target_vp[0], target_vp[1], 0.0]), -r[:, 2]
    d = r @ np.array([target_vp[0], target_vp[1], -1.0])
    return o, d / np.linalg.norm(d)


def polyline_length(points):
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def locate_on_polyline(points_vp, u, query_vp):
    """For each query point: its distance to the polyline and the parameter u there (the polyline's
    points have parameters u; linear between them)."""
    a, b = points_vp[:-1], points_vp[1:]
    ab = b - a
    den = np.maximum((ab * ab).sum(axis=1), 1e-300)
    dist, param = [], []
    for q in query_vp:
        f = np.clip(((q - a) * ab).sum(axis=1) / den, 0.0, 1.0)
        d = np.linalg.norm(a + f[:, None] * ab - q, axis=1)
        k = int(np.argmin(d))
        dist.append(d[k])
        param.append(u[k] + f[k] * (u[k + 1] - u[k]))
    return np.array(dist), np.array(param)


def arc_length_parameter(points):
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return s / s[-1]


# --- Blender's own evaluation, in bulk -------------------------------------------------------------

def pose_arrays(obj):
    """Every pose bone's evaluated head, tail (armature space), matrix (4 x 4, armature space), scale
    and rotation_quaternion channels, in the order of obj.pose.bones: ({name: index}, {what: array})."""
    bones = obj.pose.bones
    n = len(bones)
    out = {}
    for prop, width in (("head", 3), ("tail", 3), ("scale", 3), ("rotation_quaternion", 4), ("matrix", 16)):
        data = np.empty(width * n, np.float32)
        bones.foreach_get(prop, data)
        out[prop] = data.reshape(n, width)
    # foreach_get hands out Blender's float[4][4] as stored: column by column.
    out["matrix"] = out["matrix"].reshape(n, 4, 4).transpose(0, 2, 1)
    return {b.name: i for i, b in enumerate(bones)}, out


def rest_axes(obj, index):
    """For every bone, in the order of `index` (pose bones): the lengths of the x, y, z columns of its
    rest matrix (Bone.matrix_local, armature space), (n, 3), and how far that matrix is from a
    rotation (its largest |singular value - 1|), (n,). Blender's float rest matrices are not exactly
    orthonormal: up to 6e-6 off on the short bones of Rigify's bird, 1.5e-6 on the cat's spine, so a
    posed bone's column lengths (its evaluated length) move by that much under a pure rotation."""
    bones = obj.data.bones
    n = len(bones)
    data = np.empty(16 * n, np.float32)
    bones.foreach_get("matrix_local", data)
    rot = data.reshape(n, 4, 4).transpose(0, 2, 1)[:, :3, :3].astype(np.float64)
    norms, off = np.empty((len(index), 3)), np.empty(len(index))
    sv = np.linalg.svd(rot, compute_uv=False)
    for k, bone in enumerate(bones):
        norms[index[bone.name]] = np.linalg.norm(rot[k], axis=0)
        off[index[bone.name]] = np.abs(sv[k] - 1).max()
    return norms, off


def evaluate_frames(scene, obj, cam, frames):
    """Blender's evaluation at each frame (scene.frame_set): dict of stacked pose arrays, the armature's
    and the camera's world matrices (the camera's normalised)."""
    stacks, arm_m, cam_m = {}, [], []
    index = None
    for f in frames:
        scene.frame_set(int(f))
        index, arrays = pose_arrays(obj)
        for prop, data in arrays.items():
            stacks.setdefault(prop, []).append(data)
        arm_m.append(np.array(obj.matrix_world, dtype=np.float64))
        cam_m.append(camera_matrix(cam))
    out = {prop: np.array(data, np.float64) for prop, data in stacks.items()}
    rest_norms, rest_off = rest_axes(obj, index)
    out.update(index=index, world_from_armature=np.array(arm_m), world_from_camera=np.array(cam_m),
               rest_axes=rest_norms, rest_off=rest_off)
    return out


def joints_from(evaluation, joint_bones):
    """(F, J, 3) armature-space positions of (bone, "head"|"tail") pairs from evaluate_frames."""
    idx = evaluation["index"]
    cols = [evaluation["head" if end == "head" else "tail"][:, idx[b]] for b, end in joint_bones]
    return np.stack(cols, axis=1)


# --- Keys ------------------------------------------------------------------------------------------

def fcurves(obj):
    """The F-curves of the object's active action (its slot's channelbag where actions have slots)."""
    anim = obj.animation_data
    if anim is None or anim.action is None:
        return []
    if hasattr(anim, "action_slot"):
        from bpy_extras import anim_utils
        bag = anim_utils.action_get_channelbag_for_slot(anim.action, anim.action_slot)
        return list(bag.fcurves) if bag is not None else []
    return list(anim.action.fcurves)


KEY_FLOATS = ("co", "handle_left", "handle_right")
KEY_ENUMS = ("interpolation", "handle_left_type", "handle_right_type", "easing", "type")


def enum_value(prop, identifier):
    """The integer a Keyframe enum property (as key_snapshot reads it) has for an identifier."""
    return bpy.types.Keyframe.bl_rna.properties[prop].enum_items[identifier].value


def key_snapshot(obj):
    """{(data_path, index): {prop: array}} of every key of the active action, read with foreach_get:
    co and handles (float32, compared bit for bit) and the enum settings (as integers)."""
    out = {}
    for fc in fcurves(obj):
        points = fc.keyframe_points
        n = len(points)
        keys = {"group": fc.group.name if fc.group else None}
        for prop in KEY_FLOATS:
            data = np.empty(2 * n, np.float32)
            points.foreach_get(prop, data)
            keys[prop] = data.reshape(n, 2)
        for prop in KEY_ENUMS:
            data = np.empty(n, np.int32)
            points.foreach_get(prop, data)
            keys[prop] = data
        out[(fc.data_path, fc.array_index)] = keys
    return out


def bone_of(data_path):
    """The bone name of a 'pose.bones["NAME"]...' data path, else None."""
    prefix = 'pose.bones["'
    if not data_path.startswith(prefix):
        return None
    return data_path[len(prefix):data_path.index('"]', len(prefix))]


# --- Generated Rigify rigs, their shots, and what a bake must leave alone -------------------------------

def generate_rigify(metarig_add="armature_basic_human_metarig_add", make_active=True, without_face=False):
    """The rig Rigify generates (headless) from the metarig that bpy.ops.object.<metarig_add> adds,
    named Rig; the metarig (kept, hidden: rigify_parts reads it) named Metarig; the rig made the
    active object unless make_active is False. without_face: the metarig's face rigs (faces.*)
    removed first (they take most of a Human's, Wolf's or Cat's generation time: 45-62 s)."""
    enable_rigify()
    assert getattr(bpy.ops.object, metarig_add)() == {'FINISHED'}
    metarig = bpy.context.active_object
    metarig.name = "Metarig"
    if without_face:
        faces = [pb.name for pb in metarig.pose.bones if pb.rigify_type.startswith("faces.")]
        bpy.ops.object.mode_set(mode='EDIT')
        edit = metarig.data.edit_bones
        for name in faces:
            for bone in [edit[name]] + list(edit[name].children_recursive):
                edit.remove(bone)
        bpy.ops.object.mode_set(mode='OBJECT')
    before = set(bpy.data.objects)
    assert bpy.ops.pose.rigify_generate() == {'FINISHED'}
    (rig,) = [o for o in set(bpy.data.objects) - before if o.type == 'ARMATURE']
    rig.name = "Rig"
    metarig.hide_set(True)
    if make_active:
        bpy.context.view_layer.objects.active = rig
    return rig


def rigify_parts(metarig):
    """{rig type: [the metarig's bones it covers, from the one that carries the type along its
    connected single children]} of a metarig, e.g. {"spines.basic_tail": [["spine.002", "spine.001",
    "spine"]]} (the Shark's tail, base to tip)."""
    types = {pb.name: pb.rigify_type for pb in metarig.pose.bones if pb.rigify_type}
    parts = {}
    for name, kind in types.items():
        chain = [name]
        while True:
            kids = [c for c in metarig.data.bones[chain[-1]].children if c.use_connect]
            if len(kids) != 1 or kids[0].name in types:
                break
            chain.append(kids[0].name)
        parts.setdefault(kind, []).append(chain)
    return parts


def chain_rest_as(rig, names):
    """The rest joints of the bones `names` (armature space): each one's head, then the last one's tail."""
    bones = rig.data.bones
    return np.array([bones[b].head_local for b in names] + [bones[names[-1]].tail_local], dtype=np.float64)


def camera_and_stroke(rig, rest_as, hint_ws, frames, stroke="arc_steady", width=1.1, timed=True):
    """A perspective camera across the rest line `rest_as` (seen from about `hint_ws`) and a pen stroke
    named Stroke in front of it, about as long as the line: timed, the recorded pen's points (as float32)
    and timing; else its points only (the bake takes the scene's range). Returns the camera, the stroke's
    points (world space, float64) and the Grease Pencil object."""
    line_ws = rest_line_ws(rig, rest_as)
    cam = add_fitted_camera(line_ws, view_direction(line_ws, hint_ws, tilt=0.2), orthographic=False, frames=frames)
    shape, delta_time = stroke_shape(stroke)
    points_ws = fitted_stroke_ws(cam, line_ws, shape, width_factor=width)
    if not timed:
        return cam, points_ws, U.add_stroke("Stroke", points_ws)
    points_ws = points_ws.astype(np.float32)
    gp = U.add_stroke("Stroke", points_ws, delta_time)
    return cam, points_ws.astype(np.float64), gp


def joints_vp(rig, cam, frames, joint_bones):
    """Blender's evaluation of the whole rig at each frame: the joints `joint_bones` ((bone, end) pairs)
    projected into the camera's view plane (F, J, 2); the camera's world matrices; the joints in armature
    space."""
    ev = evaluate_frames(bpy.context.scene, rig, cam, frames)
    joints_as = joints_from(ev, joint_bones)
    out = []
    for f in range(len(frames)):
        m = ev["world_from_armature"][f]
        joints_ws = joints_as[f] @ m[:3, :3].T + m[:3, 3]
        out.append(to_view_plane(ev["world_from_camera"][f], joints_ws, orthographic=False))
    return np.array(out), ev["world_from_camera"], np.asarray(joints_as)


def distances_to_line(joints_vp, world_from_camera, stroke_ws, targets_vp):
    """Per frame and joint (joints_vp (F, J, 2), as joints_vp gives them), its distance to the drawn line
    (the stroke's projection by that frame's camera) and to its target on the line of action
    (targets_vp, the bake's), both over the stroke's projected length: two (F, J) arrays."""
    to_line, to_target = [], []
    for f in range(len(joints_vp)):
        stroke_vp = to_view_plane(world_from_camera[f], stroke_ws, orthographic=False)
        size = polyline_length(stroke_vp)
        d, _ = locate_on_polyline(stroke_vp, arc_length_parameter(stroke_vp), joints_vp[f])
        to_line.append(d / size)
        to_target.append(np.linalg.norm(joints_vp[f] - targets_vp[f], axis=1) / size)
    return np.array(to_line), np.array(to_target)


def _rna_value(value):
    if isinstance(value, float):
        return round(value, 6)
    if hasattr(value, "__len__") and not isinstance(value, str):
        flat = np.array(value, dtype=np.float64).ravel() if len(value) else np.zeros(0)
        return tuple(np.round(flat, 6))
    if hasattr(value, "name") and not isinstance(value, (str, int, bool)):
        return value.name
    return value


def rna_settings(data, skip=()):
    """Every property of an RNA struct that is a value (numbers, flags, enums, strings, arrays, the name
    of a pointed-to ID or bone), as a sorted tuple."""
    out = []
    for prop in data.bl_rna.properties:
        key = prop.identifier
        if key in skip or key == "rna_type" or prop.type == 'COLLECTION':
            continue
        if prop.type == 'POINTER' and not isinstance(getattr(data, key), bpy.types.ID):
            continue
        out.append((key, _rna_value(getattr(data, key))))
    return tuple(out)


def rig_state(rig, keyed=(), every_setting=False):
    """Everything of the rig a bake must leave alone: every bone's settings, every constraint (with its
    influence and target), every pose bone's rotation mode and (off the keyed bones) channels, the rig's
    custom properties (the IK/FK switches) and its drivers. With every_setting, the bones' and the
    constraints' every RNA value (Child Of's inverse, Stretch To's rest length) and the bones' collections,
    and the bone collections' visibility."""
    anim = rig.animation_data
    if every_setting:
        state = {
            "bones": [(b.name, rna_settings(b, skip=("select", "select_head", "select_tail")),
                       tuple(c.name for c in b.collections)) for b in rig.data.bones],
            "collections": [(c.name, c.is_visible) for c in rig.data.collections_all],
            "constraints": [(pb.name, rna_settings(c, skip=("active", "show_expanded", "is_override_data_editable")))
                            for pb in rig.pose.bones for c in pb.constraints],
        }
    else:
        state = {
            "bones": [(b.name, b.parent.name if b.parent else None, b.use_connect, b.inherit_scale,
                       b.use_inherit_rotation, b.use_local_location, tuple(b.head_local), tuple(b.tail_local))
                      for b in rig.data.bones],
            "constraints": [(pb.name, c.name, c.type, round(c.influence, 6), c.enabled, getattr(c, "subtarget", ""))
                            for pb in rig.pose.bones for c in pb.constraints],
        }
    state.update({
        "modes": [(pb.name, pb.rotation_mode) for pb in rig.pose.bones],
        "channels": [(pb.name, tuple(pb.location), tuple(pb.rotation_quaternion), tuple(pb.rotation_euler),
                      tuple(pb.scale)) for pb in rig.pose.bones if pb.name not in keyed],
        "properties": [(pb.name, k, float(pb[k])) for pb in rig.pose.bones for k in pb.keys()
                       if isinstance(pb[k], (int, float))],
        "drivers": 0 if anim is None else len(anim.drivers),
    })
    return state


def keyed_bones(rig):
    """The bones the rig's keys are on."""
    return {bone_of(path) for path, _ in U.all_keys(rig)}


def refused(rig, bake, *words, state=rig_state):
    """bake() raises a BakeError in one line holding every one of `words`, and leaves the rig as it was
    (state(rig)) and unkeyed; the message."""
    before = state(rig)
    with pytest.raises(U.addon("errors").BakeError) as info:
        bake()
    text = str(info.value)
    assert "\n" not in text
    for word in words:
        assert word in text, text
    assert state(rig) == before
    assert keyed_bones(rig) == set()
    return text


def draw_bent_key_lines(rest_ws, view_ws, key_frames, bends, stroke="Stroke", layer="Lines"):
    """Key lines from a line's base (rest_ws: its rest joints, world space), each an arc in the plane
    facing the view direction view_ws, bent by `bends[k]` radians over the line's length, drawn on
    Grease Pencil object `stroke`'s layer at key_frames[k]: the arcs' points (world space)."""
    from sketch_util import draw
    length = float(np.linalg.norm(np.diff(rest_ws, axis=0), axis=1).sum())
    start = np.asarray(rest_ws[0])
    axis = (rest_ws[-1] - rest_ws[0]) / np.linalg.norm(rest_ws[-1] - rest_ws[0])
    side = np.cross(view_ws, axis)
    side /= np.linalg.norm(side)
    lines = []
    for frame, bend in zip(key_frames, bends):
        s = np.linspace(0.0, length, 25)
        if abs(bend) < 1e-9:
            along, across = s, np.zeros_like(s)
        else:  # the arc's points: along `axis` turning towards `side` (integrated exactly)
            k = bend / length
            along, across = np.sin(k * s) / k, (1.0 - np.cos(k * s)) / k
        points = start + along[:, None] * axis + across[:, None] * side
        draw(stroke, layer, frame, points)
        lines.append(points)
    return lines
