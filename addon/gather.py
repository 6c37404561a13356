# SPDX-License-Identifier: GPL-3.0-or-later
"""A bake's first step: a stored motion and the scene read into the core's arrays (no writes).

gather(context, motion) reads everything a bake needs (the body line's rest settings, the camera
and armature at every frame, the strokes of every applied layer) into a Gathered: the core's rig,
base and layers as plain dicts of numpy arrays, and what the commit step needs. It checks what it
reads (BakeError, one line, naming the motion and layer) and writes nothing: a live re-bake or a
preview can gather and solve without committing. The motion it returns is the stored one brought
up to date (over-sketched keys following their keyframes, references taken): the commit step
stores it.
"""

from dataclasses import dataclass, field, replace

import bpy
import numpy as np

from . import compat
from . import motion as M
from .chain import check_frames, resolve_body_line
from .errors import BakeError


@dataclass
class Gathered:
    motion: object              # the motion.Motion baked (brought up to date)
    arm: object                 # the armature object
    cam: object                 # the camera object
    gp: object                  # the base's Grease Pencil object
    names: list                 # the body line's bones, in line order
    common: int                 # the index of their common ancestor
    frames: tuple               # (start, end) baked, both included
    inherit_scale: list         # per line bone, the Inherit Scale the bake assumes (and sets)
    rig: dict                   # the core's rig
    base: dict                  # the core's base
    layers: list                # the core's layers (the applied ones, bottom first)
    layer_names: list           # the motion's name of each of those layers
    key_frames: list            # the frames of each of those layers' keys, in the order given to the core
    default_span: float         # a key's interval each side without a neighbour, in time units
    key_tolerance: float        # sparse keys: their tolerance; None: a key every frame
    use_keys: bool              # the base is key lines
    where: str                  # what the base read, in words
    points: int                 # how many stroke points the base read
    notes: list = field(default_factory=list)  # what the bake changed in the motion, in words
    range_why: str = ""         # why these frames: "the scene's range", "the drawing's 2 s at 24 fps", ...
    warnings: list = field(default_factory=list)  # what is wrong with the strokes as the camera sees them
    controls: object = None     # controls.ControlLine when the line was mapped to its controls (settings kept)
    connected: list = None      # per line bone, whether its head is held at its parent's tail (as the core takes it)
    spine: object = None        # spine.SpineLine (or neck.NeckLine) when the line is solved on its visible chain and keyed on its controls
    curl: object = None         # tail.TailLine when the controls' line is solved plain and their curl undone after
    secondaries: list = field(default_factory=list)  # the motion's unmuted secondary layers (baked after it)

    @property
    def chain(self):
        return [self.arm.data.bones[n] for n in self.names]


def _object(name, kind, label):
    obj = bpy.data.objects.get(name)
    if obj is None:
        raise BakeError(f"there is no object named {name!r} (the {label})")
    if obj.type != kind:
        raise BakeError(f"object {name!r} is a {obj.type.lower()}, not a {kind.lower()} (the {label})")
    return obj


def resolve_camera(scene, name, found=True, what=None):
    """The camera a bake sees through: the named one, else the scene's."""
    what = what or "the camera"
    if name:
        if not found:
            raise BakeError(f"{what} {name!r} was deleted: choose another camera")
        cam = _object(name, 'CAMERA', what.removeprefix("the "))
    else:
        cam = scene.camera
        if cam is None:
            raise BakeError(f"scene {scene.name!r} has no camera: set one or pass --camera")
    if cam.type != 'CAMERA':
        raise BakeError(f"the scene's camera {cam.name!r} is not a camera object")
    if cam.data.type not in {'PERSP', 'ORTHO'}:
        raise BakeError(f"camera {cam.name!r} is panoramic: only perspective and orthographic cameras are supported")
    return cam


def _animated(obj):
    """Whether obj's world matrix may change over time: its transform animated or driven, NLA
    strips, constraints, or a parent that may move. (Keys on an armature's bones alone do not move
    the object.)"""
    while obj is not None:
        if len(obj.constraints) or compat.transform_animated(obj):
            return True
        if obj.parent_type == 'BONE' and obj.parent is not None and obj.parent.animation_data is not None:
            return True
        obj = obj.parent
    return False


def world_matrices(scene, frame_numbers, *objects):
    """For each object, len(frame_numbers) x 4 x 4 world matrices, one per frame (the scene is
    stepped through the frames only when one of them may move). Cameras lose their scale, as
    Blender's view does."""
    def matrix(obj):
        m = obj.matrix_world.normalized() if obj.type == 'CAMERA' else obj.matrix_world
        return np.array(m, dtype=np.float64)
    if not any(_animated(obj) for obj in objects):
        return [np.repeat(matrix(obj)[None], len(frame_numbers), axis=0) for obj in objects]
    per_frame = _over_frames(scene, frame_numbers, lambda: [matrix(obj) for obj in objects])
    return [np.array([m[k] for m in per_frame]) for k in range(len(objects))]


def _over_frames(scene, frame_numbers, read):
    """read() at each of the frames (the scene stepped through them, then put back where it was)."""
    current = scene.frame_current, scene.frame_subframe
    out = []
    try:
        for f in frame_numbers:
            scene.frame_set(int(f))
            out.append(read())
    finally:
        scene.frame_set(current[0], subframe=current[1])
    return out


def bones_moving(arm, bone, skip=()):
    """The bones of armature object `arm` whose motion may move bone `bone`: it, its ancestors, the
    bones their enabled constraints follow, and so on (the bones in `skip` and beyond them aside)."""
    bones, pose = arm.data.bones, arm.pose.bones
    seen, todo, out = set(skip), [bone], []
    while todo:
        name = todo.pop()
        if name in seen or name not in bones:
            continue
        seen.add(name)
        out.append(name)
        if bones[name].parent is not None:
            todo.append(bones[name].parent.name)
        todo += [c.subtarget for c in pose[name].constraints
                 if c.enabled and getattr(c, "target", None) == arm and getattr(c, "subtarget", "")]
    return out


def _moves_over_frames(arm, parent, line):
    """Whether bone `parent` of armature object `arm` may move over the frames: one of the bones
    that may move it (bones_moving), not counting the line's own bones, has keys or a driven channel."""
    anim = arm.animation_data
    if anim is None or (anim.action is None and not len(anim.nla_tracks) and not len(anim.drivers)):
        return False
    return any(compat.bone_keyed_channels(arm, name)
               or any(fc.data_path.startswith(f'pose.bones["{bpy.utils.escape_identifier(name)}"]') for fc in anim.drivers)
               for name in bones_moving(arm, parent, skip=line))


def _pose_per_frame(scene, arm, bone, frame_numbers):
    """The bone's evaluated pose (armature space) at each frame: F x 4 x 4."""
    return np.array(_over_frames(scene, frame_numbers, lambda: np.array(arm.pose.bones[bone].matrix, dtype=np.float64)))


def check_in_front(cam, world_from_camera, frame_numbers, points_ws, what):
    """A perspective camera sees only what lies in front of it: every point must be beyond its clip
    start at every frame (world_from_camera: F x 4 x 4 without scale, one per frame)."""
    if cam.data.type != 'PERSP':
        return
    forward_ws = -world_from_camera[:, :3, 2]
    depth = np.asarray(points_ws) @ forward_ws.T - np.einsum("fk,fk->f", world_from_camera[:, :3, 3], forward_ws)
    near = cam.data.clip_start
    if depth.min() >= near:
        return
    point, frame = np.unravel_index(np.argmin(depth), depth.shape)
    depth_min = float(depth[point, frame])
    verb = "reaches behind" if depth_min <= 0.0 else "comes closer than the clip start to"
    raise BakeError(f"{what} {verb} camera {cam.name!r} (point {point} at depth {depth_min:.3g} at frame "
                    f"{list(frame_numbers)[frame]}; clip start {near:g}): move the camera back so that the whole "
                    "stroke lies in front of it")


# [R] A stroke drawn on a plane turned more than this from facing the camera is foreshortened enough
# (lengths shortened by more than 13%) to say so: the line of action lives in the camera's view plane.
FORESHORTENED_DEGREES = 30.0


class ViewWarning(str):
    """A view warning: the full line (the str itself: the Info editor, the command line, --report)
    and `short`, the same in a few words for the status bar."""

    def __new__(cls, line, short=""):
        self = super().__new__(cls, line)
        self.short = short or line
        return self


def view_warnings(scene, cam, world_from_camera, points_ws, what, frame_numbers, noun="the stroke"):
    """What is wrong with a stroke as the bake's camera sees it, in one line each (the bake still
    runs): drawn on a plane far from facing the camera, or partly outside the camera's frame.
    world_from_camera: F x 4 x 4 (scale removed), one per frame of frame_numbers. Each a ViewWarning,
    its short form naming the stroke as `noun`."""
    out = []
    points = np.asarray(points_ws, dtype=np.float64)
    if len(points) < 2:
        return out
    m0 = world_from_camera[0]
    centre = points.mean(axis=0)
    view = -m0[:3, 2] if cam.data.type == 'ORTHO' else centre - m0[:3, 3]
    view = view / (np.linalg.norm(view) or 1.0)
    _, sv, vt = np.linalg.svd(points - centre, full_matrices=False)
    if sv[0] > 0.0 and len(sv) > 1 and sv[1] > 0.05 * sv[0]:
        # A drawing plane: the angle between its normal and the view direction.
        normal = vt[-1]
        angle = float(np.degrees(np.arccos(min(1.0, abs(float(normal @ view))))))
    elif sv[0] > 0.0:
        # A straight stroke: how far it turns away from the view plane.
        angle = float(np.degrees(np.arcsin(min(1.0, abs(float(vt[0] @ view))))))
    else:
        angle = 0.0
    if angle > FORESHORTENED_DEGREES:
        out.append(ViewWarning(f"{what} is drawn on a plane turned {angle:.0f} degrees away from camera {cam.name!r}, "
                               "which sees it foreshortened: draw it looking through the camera (Look Through Camera "
                               "in the panel)", f"{noun} is foreshortened from the camera"))
    # Inside the camera's frame (its view frame, shift and sensor fit included), at the first, middle
    # and last frames.
    corners = np.array([tuple(c) for c in cam.data.view_frame(scene=scene)])
    lo, hi = corners[:, :2].min(axis=0), corners[:, :2].max(axis=0)
    depth = -corners[0, 2]
    picks = sorted({0, len(frame_numbers) // 2, len(frame_numbers) - 1})
    for k in picks:
        inv = np.linalg.inv(world_from_camera[k])
        p_cs = points @ inv[:3, :3].T + inv[:3, 3]
        if cam.data.type == 'ORTHO':
            xy = p_cs[:, :2]
        else:
            z = np.where(p_cs[:, 2] < 0.0, -p_cs[:, 2], np.nan)
            xy = p_cs[:, :2] * (depth / z)[:, None]
        outside = ~((xy >= lo) & (xy <= hi)).all(axis=1)
        if outside.any():
            out.append(ViewWarning(f"{int(outside.sum())} of the {len(points)} points of {what} lie outside camera "
                                   f"{cam.name!r}'s frame at frame {list(frame_numbers)[k]}: the body will leave the "
                                   "shot there", f"{noun} leaves the camera's frame"))
            break
    return out


def _enum_identifiers(struct, prop, _cache={}):
    """{value: identifier} of an enum property of a Blender type (read once)."""
    key = (struct, prop)
    if key not in _cache:
        _cache[key] = {item.value: item.identifier for item in struct.bl_rna.properties[prop].enum_items}
    return _cache[key]


def _line_arrays(bones, names):
    """The rest settings of the line's bones (in line order), read in bulk from every bone of the
    armature: matrix_local (n x 4 x 4, armature space, row-major), length, use_inherit_rotation and
    use_local_location (n flags), and inherit_scale (n identifiers)."""
    row_of = {name: k for k, name in enumerate(bones.keys())}
    rows = [row_of[name] for name in names]
    count = len(row_of)

    def get(prop, width, dtype):
        buf = np.empty(count * width, dtype)
        bones.foreach_get(prop, buf)
        return buf.reshape(count, width)[rows] if width > 1 else buf[rows]
    # foreach_get hands out Blender's float[4][4] as stored, column by column: transposed here.
    out = {"matrix_local": get("matrix_local", 16, np.float32).reshape(-1, 4, 4).transpose(0, 2, 1).astype(np.float64),
           "length": get("length", 1, np.float32).astype(np.float64)}
    for prop in ("use_inherit_rotation", "use_local_location"):
        out[prop] = get(prop, 1, bool)
    modes = _enum_identifiers(bpy.types.Bone, "inherit_scale")
    out["inherit_scale"] = [modes[int(v)] for v in get("inherit_scale", 1, np.uint8)]
    return out


def line_joints(arm, from_bone, to_bone, even=False):
    """A body line of armature object `arm`: its joints as the core takes them, [(bone name, "head" |
    "tail")] in line order, and their parameters s along it (by rest length, or evenly), from the
    rest pose (the line's few bones read one by one). BakeError when it is not a body line."""
    import spacetime_sketch_native as native
    bones = arm.data.bones
    names, common = resolve_body_line({b.name: (b.parent.name if b.parent else None) for b in bones},
                                      from_bone, to_bone, f"armature {arm.name!r}")
    rest_as = np.array([np.array(bones[n].matrix_local, dtype=np.float64) for n in names])
    refs, s = native.line_joints(rest_as, [float(bones[n].length) for n in names], common, even)
    return [(names[b], end) for b, end in refs], np.asarray(s)


def connected(bone):
    """Whether the bone's head is held at its parent's tail (its location does not move it there)."""
    return bone.use_connect and bone.parent is not None


def _layer_of(motion, layer):
    """The Grease Pencil object and layer a motion's layer refers to (BakeError naming what is gone)."""
    where = f"layer {layer.name!r} of motion {motion.name!r}"
    if not layer.stroke_found:
        raise BakeError(f"the Grease Pencil object {layer.stroke!r} of {where} was deleted: undo the deletion, or "
                        "point the layer at another object")
    obj = bpy.data.objects.get(layer.stroke)
    if obj is None or obj.type != 'GREASEPENCIL':
        raise BakeError(f"the Grease Pencil object {layer.stroke!r} of {where} is gone (deleted or renamed)")
    gp_layer = compat.find_layer(obj, layer.gp_layer)
    if gp_layer is None:
        names = ", ".join(repr(x.name) for x in obj.data.layers) or "none"
        raise BakeError(f"{where} refers to the Grease Pencil layer {layer.gp_layer!r} of {obj.name!r}, which is "
                        f"gone (deleted or renamed; its layers: {names})")
    return obj, gp_layer


def _frame_of(frames, frame):
    """Frame's index among the baked frames, clamped (a key's own view)."""
    return int(min(max(frame, frames[0]), frames[1]) - frames[0])


def _read_base(motion):
    """The base's strokes: (gp object, gp layer, key lines [(frame, points_ws)] or None, the curve's
    (points_ws, delta_time) or None, the base layer brought up to date, notes)."""
    s = motion.settings
    base_layer = motion.base
    gp, gp_layer = _layer_of(motion, base_layer)
    notes = []
    stroke_frames = compat.stroke_frames(gp, gp_layer)
    use_keys = s.lines == "keys" or (s.lines == "auto" and len(stroke_frames) >= 2)
    if use_keys:
        keys = compat.read_key_lines(gp, gp_layer)
        if not keys:
            raise BakeError(f"layer {gp_layer.name!r} of {gp.name!r} (the base of motion {motion.name!r}) has no "
                            "stroke on any keyframe")
        for frame, points in keys:
            if len(points) < 2:
                raise BakeError(f"the key line at frame {frame} of {gp.name!r} has {len(points)} point"
                                f"{'' if len(points) == 1 else 's'}: at least 2 are needed")
        return gp, gp_layer, keys, None, base_layer, notes
    frame = base_layer.frame
    stroke = compat.read_keyframe_stroke(gp, gp_layer, frame)
    if stroke is None:
        if len(stroke_frames) == 1:  # its one keyframe was slid in the Dope Sheet: follow it
            notes.append(f"the base's keyframe moved from frame {frame} to {stroke_frames[0]}")
            frame = stroke_frames[0]
            base_layer = replace(base_layer, frame=frame)
            stroke = compat.read_keyframe_stroke(gp, gp_layer, frame)
        else:
            raise BakeError(f"the base of motion {motion.name!r} is the stroke at frame {frame} of layer "
                            f"{gp_layer.name!r} of {gp.name!r}, but that keyframe is gone (deleted or moved)"
                            + (f"; the layer has strokes at frames {', '.join(map(str, stroke_frames))}"
                               if stroke_frames else ""))
    points_ws, _ = stroke
    if len(points_ws) < 2:
        raise BakeError(f"the stroke of {gp.name!r} (layer {gp_layer.name!r}, frame {frame}) has {len(points_ws)} "
                        f"point{'' if len(points_ws) == 1 else 's'}: at least 2 are needed")
    return gp, gp_layer, None, stroke, base_layer, notes


def drawing_duration(points_ws, delta_time):
    """How long the pen took to draw a stroke, in seconds (its cleaned timing), or 0 without pen timing."""
    if delta_time is None:
        return 0.0
    import spacetime_sketch_native as native
    try:
        return float(native.clean_timing(points_ws, delta_time)[4])
    except ValueError:
        return 0.0


def frame_range(scene, motion, curve, scene_follows=False):
    """The frames a motion bakes, (start, end), and in words why: its own range, the scene's, or the
    drawing's own duration (range "drawing"; "auto" when the base is a curve drawn with pen timing)
    at the motion's speed, from its start frame. scene_follows: the scene's range is set to the
    motion's after the bake (Quick Start's motion: operations.scene_follows), so it may lie outside it."""
    mode = motion.range
    scene_range = (scene.frame_start, scene.frame_end)
    if mode == "custom":
        frames, why = tuple(motion.frames), "its own range"
    elif mode == "scene" or (mode == "auto" and (curve is None or drawing_duration(*curve) <= 0.0)):
        frames, why = scene_range, "the scene's range"
    else:
        if curve is None:
            raise BakeError(f"motion {motion.name!r} lasts as long as its drawing, but its base is key lines (their "
                            "keyframes are their times): bake it over the scene's range or a range of its own")
        duration = drawing_duration(*curve)
        if duration <= 0.0:
            raise BakeError(f"motion {motion.name!r} lasts as long as its drawing, but its base stroke has no pen "
                            "timing (drawn from a script, or converted): bake it over the scene's range or a range "
                            "of its own")
        fps = scene.render.fps / scene.render.fps_base
        speed = motion.settings.speed
        length = max(1, int(round(duration * fps / speed)))
        frames = (motion.start, motion.start + length)
        why = (f"the drawing's {duration:.2g} s at {fps:g} fps" + (f", {speed:g}x as fast" if speed != 1.0 else ""))
        if (frames[1] > scene_range[1] or frames[0] < scene_range[0]) and not scene_follows:
            raise BakeError(f"motion {motion.name!r} lasts as long as its drawing, {duration:.2g} s: frames "
                            f"{frames[0]}-{frames[1]} go outside the scene's frames {scene_range[0]}-{scene_range[1]}: "
                            f"widen the scene's frame range, raise the motion's speed (to {length / (scene_range[1] - frames[0]) * speed:.2g} "
                            "or more fits), or bake over the scene's range")
    check_frames(*frames, scene_range=None if scene_follows else scene_range)
    return frames, why


def gather(context, motion, arm, known_poses=None, scene_follows=False):
    """Reads a stored motion of armature object `arm` and the scene into a Gathered. Raises
    BakeError on bad input; writes nothing. known_poses: {bone: (F, 4, 4) its pose at each of the
    motion's frames} as a bake just written gives them (a secondary line on its main line's bones:
    read there instead of stepping the scene through the frames). scene_follows: frame_range's."""
    scene = context.scene
    s = motion.settings
    if arm.mode == 'EDIT':
        raise BakeError(f"armature {arm.name!r} is in edit mode: leave edit mode first")
    M.check_layers_apart(motion)
    cam = resolve_camera(scene, motion.camera, motion.camera_found, f"the camera of motion {motion.name!r}")
    gp, gp_layer, keys, curve, updated_base, notes = _read_base(motion)
    use_keys = keys is not None
    frames, range_why = frame_range(scene, motion, curve, scene_follows)
    compat.scene_to_action(arm)(np.arange(frames[0], frames[1] + 1.0))  # NLA tweak mode: keyable there?

    bones = arm.data.bones
    names, common = resolve_body_line({b.name: (b.parent.name if b.parent else None) for b in bones},
                                      motion.from_bone, motion.to_bone, f"armature {arm.name!r}")
    from . import controls, neck, rig_safety, spine, tail
    # A line named by what the animator sees (ORG/DEF bones, or controls through mechanism bones):
    # the controls that move it, when they are a chain in disguise (else one line refusing it), or
    # a visible chain whose segments are each carried by one control hanging from an anchor (the
    # Rigify spine: solved on the visible chain, then turned into the controls' channels).
    spine_line, mapping, tail_line = None, None, None
    protected = rig_safety.untouchable(rig_safety.read_bone_facts(arm, names), names, set(s.allow_bones))
    neck_line = None
    if protected:
        # Rigify's neck and head: solved on the visible line, set on its controls through Blender's evaluation.
        neck_line = neck.resolve(arm, names, set(s.allow_bones), (motion.from_bone, motion.to_bone), scene)
    if protected and neck_line is None:
        spine_line = spine.resolve(arm, motion.from_bone, motion.to_bone, set(s.allow_bones), context)
    if spine_line is None and neck_line is None and protected:
        # Rigify's tail: its controls' curl undone on their plain chain (safety checked there).
        tail_line = tail.resolve(context, arm, names, set(s.allow_bones), (motion.from_bone, motion.to_bone))
    if neck_line is not None:
        if not use_keys and not s.trail_behind > 0.0:
            raise BakeError(f"the neck and head {neck_line.visible[0]!r}..{neck_line.visible[-1]!r} turn about the "
                            f"neck's base, which the body holds: a space-time curve would carry it along; draw them "
                            f"as key lines (a stroke on each of two or more keyframes of one layer), or bake the spine")
        names, common = list(neck_line.visible), 0  # (its controls' safety checked by neck.resolve)
        notes.append(f"keyed the controls {', '.join(neck_line.controls)} that move {neck_line.visible[0]}.."
                     f"{neck_line.visible[-1]} (set frame by frame through Blender's evaluation of the rig)")
    elif tail_line is not None:
        if not use_keys and not s.trail_behind > 0.0:  # (a tail continuing the spine follows its curve)
            raise BakeError(f"the tail {tail_line.controls[0]!r}..{tail_line.controls[-1]!r} turns about its base, which "
                            f"the body holds: a space-time curve would carry it along; draw it as key lines (a stroke "
                            f"on each of two or more keyframes of one layer), or bake the spine")
        mapping = tail_line.mapping
    elif spine_line is None:
        mapping = controls.resolve(context, arm, names, common, set(s.allow_bones))
    if spine_line is not None:
        rig_safety.check_untouched(arm, spine_line.controls, set(s.allow_bones))
        names, common = list(spine_line.visible), 0
        notes.append(f"keyed the controls {', '.join(spine_line.controls)} that move "
                     f"{spine_line.visible[0]}..{spine_line.visible[-1]}")
    if mapping is not None:
        names, common = mapping.names, mapping.common
        notes.append(f"keyed the controls {', '.join(names)} that move {mapping.asked[0]}..{mapping.asked[-1]}"
                     + (" (their curl taken out of their own rotations)" if tail_line is not None else ""))
    if spine_line is None and tail_line is None and neck_line is None:
        rig_safety.check_untouched(arm, names, set(s.allow_bones))
    chain = [bones[n] for n in names]
    ancestor = chain[common]

    line = _line_arrays(bones, names)
    if spine_line is not None:
        # The virtual chain: the visible bones' rest geometry as a plain connected chain from its
        # root, in armature space (its root's parent taken as the identity).
        parent_pose = parent_rest = np.eye(4)
    elif ancestor.parent is not None:
        parent_rest = np.array(ancestor.parent.matrix_local, dtype=np.float64)
        known = (known_poses or {}).get(ancestor.parent.name)
        if known is not None and len(known) == frames[1] - frames[0] + 1:
            parent_pose = np.array(known)  # (per frame, as the keys just written put it)
            if np.abs(parent_pose - parent_pose[0]).max() <= 1e-12:
                parent_pose = parent_pose[0]  # (it stays still)
        else:
            # The pose as Blender evaluates the keys now, also those a bake just wrote (another
            # motion's): what a bake after saving and opening the file again would read.
            context.view_layer.update()
            parent_pose = np.array(arm.pose.bones[ancestor.parent.name].matrix, dtype=np.float64)
    else:
        parent_pose = parent_rest = np.eye(4)
    # A line whose parent moves over the frames (keyed, or moved by keyed bones through its
    # ancestors and constraints: an arm on a baked spine, a wing on a flying body) is matched in
    # each frame's pose of the parent (the core takes one per frame).
    if spine_line is None and ancestor.parent is not None and (
            parent_pose.ndim == 3 or _moves_over_frames(arm, ancestor.parent.name, names)):
        if parent_pose.ndim != 3:
            parent_pose = _pose_per_frame(scene, arm, ancestor.parent.name, range(frames[0], frames[1] + 1))
        notes.append(f"matched in each frame's pose of {ancestor.parent.name!r}, which moves over the motion's frames")
    # A bone's stretch must not pass down the line unless the user wants it: the children (every
    # line bone but the common ancestor) get Inherit Scale None when the file is written.
    # On controls (mapping) the rig's settings are kept: the core takes them as the pose follows them.
    if spine_line is not None or neck_line is not None:
        inherit_scale = ['FULL'] + ['NONE'] * (len(names) - 1)
        line["use_inherit_rotation"] = np.ones(len(names), bool)
        line["use_local_location"] = np.ones(len(names), bool)
    elif mapping is not None:
        inherit_scale = list(mapping.inherit_scale)
    else:
        inherit_scale = [mode if (k == common or s.inherit_stretch) else 'NONE'
                         for k, mode in enumerate(line["inherit_scale"])]
    if spine_line is not None:
        connected_line = [False] + [True] * (len(names) - 1)
    elif neck_line is not None:  # (held at its base, where the body carries it)
        connected_line = [True] * len(names)
    else:
        connected_line = list(mapping.connected) if mapping is not None else [connected(b) for b in chain]
    if neck_line is not None:
        neck_line = replace(neck_line, frames=tuple(frames), parent_pose_as=parent_pose, parent_rest_as=parent_rest)
    frame_numbers = range(frames[0], frames[1] + 1)
    world_from_camera, world_from_armature = world_matrices(scene, frame_numbers, cam, arm)
    rig = dict(rest_as=line["matrix_local"], length=line["length"], inherit_scale=inherit_scale,
               inherit_rotation=line["use_inherit_rotation"].tolist(),
               local_location=line["use_local_location"].tolist(),
               connected=connected_line, common=common,
               root_parent_pose_as=parent_pose, root_parent_rest_as=parent_rest,
               world_from_armature=world_from_armature, world_from_camera=world_from_camera,
               orthographic=cam.data.type == 'ORTHO', joints=s.joints, bone_stretch=s.bone_stretch)
    span = float(frames[1] - frames[0])

    def time_of(frame):
        return (float(frame) - frames[0]) / span

    # The base, in the core's words.
    if use_keys:
        key_frames = np.array([f for f, _ in keys], dtype=np.float64)
        key_cameras = world_matrices(scene, key_frames, cam)[0]
        for (frame, points), camera_ws in zip(keys, key_cameras):
            check_in_front(cam, camera_ws[None], [frame], points, f"the key line at frame {frame} of {gp.name!r}")
        base = {"kind": "key_lines", "lines_ws": [p for _, p in keys], "t": (key_frames - frames[0]) / span,
                "world_from_camera": key_cameras}
        if s.loop > 0.0:
            if not key_frames[-1] - key_frames[0] < s.loop:
                raise BakeError(f"the key lines of motion {motion.name!r} span frames {int(key_frames[0])}-"
                                f"{int(key_frames[-1])}: a loop of {s.loop:g} frames must be longer than that (the keys "
                                "of one period repeat every loop)")
            base["period"] = float(s.loop) / span
        if s.carried:  # (a secondary line's, drawn relative to what it hangs from)
            base["carried"] = True
        warnings = []
        for (frame, points), camera_ws in zip(keys, key_cameras):
            warnings += view_warnings(scene, cam, camera_ws[None], points, f"the key line at frame {frame} of {gp.name!r}",
                                      [frame], noun="a key line")
        points_count = sum(len(p) for _, p in keys)
        where = (f"layer {gp_layer.name!r}, {len(keys)} key line{'s' if len(keys) != 1 else ''} at frames "
                 + ", ".join(str(int(f)) for f in key_frames))
    else:
        points_ws, delta_time = curve
        where = f"layer {gp_layer.name!r}, frame {updated_base.frame}"
        check_in_front(cam, world_from_camera, frame_numbers, points_ws, f"the stroke of {gp.name!r}")
        warnings = view_warnings(scene, cam, world_from_camera, points_ws, f"the stroke of {gp.name!r}", frame_numbers)
        base = {"kind": "curve", "stroke_ws": points_ws, "delta_time": delta_time, "timing": s.timing,
                "stretch": s.stretch, "behavior": s.behavior,
                "max_stretch": float("inf") if s.max_stretch is None else s.max_stretch}
        if s.trail_behind > 0.0:  # (a line continuing the motion's, behind it)
            base["trail_behind"] = float(s.trail_behind)
        points_count = len(points_ws)
        if s.loop > 0.0:
            raise BakeError(f"motion {motion.name!r} loops every {s.loop:g} frames, but its base is a space-time curve: "
                            "a loop repeats key lines (set Loop to 0, or draw key lines)")

    # The layers above it, bottom first; each over-sketch layer's keys follow its keyframes.
    layers, layer_names, key_frames = [], [], []
    updated = [updated_base]
    default_span = float(s.key_span) / span
    secondaries = []
    for layer in motion.layers[1:]:
        if layer.kind == M.SECONDARY:  # (baked after the motion, on its keys: operations._bake)
            updated.append(layer)
            if not layer.mute:
                secondaries.append(layer)
            continue
        if layer.kind == M.TWIST:
            if any(c.u is not None for c in layer.cans):  # cans at points of the curve: their frames now
                layer = replace(layer, cans=_curve_timed(rig, base, layer, frames, use_keys, motion.name))
            updated.append(layer)
            if not layer.cans:
                notes.append(f"the twist layer {layer.name!r} has no cans yet")
            elif not layer.mute:
                for can in layer.cans:
                    if not frames[0] <= can.frame <= frames[1]:
                        raise BakeError(f"the can at {can.s:g}@{can.frame:g} of the twist layer {layer.name!r} of motion "
                                        f"{motion.name!r} lies outside the motion's frames {frames[0]}-{frames[1]}: "
                                        "move it inside them, or widen the motion's range")
                layers.append({"kind": "twist", "cans": np.array([(c.s, time_of(c.frame), c.angle) for c in layer.cans],
                                                                  dtype=np.float64)})
                layer_names.append(layer.name)
                key_frames.append([])
            continue
        if layer.kind == M.WAVE:
            entry, layer = _wave_entry(scene, cam, motion, layer, frames, warnings)
            updated.append(layer)
            if entry is None:
                notes.append(f"the wave layer {layer.name!r} has no stroke yet: draw the wave on its Grease Pencil "
                             f"layer {layer.gp_layer!r}")
            elif not layer.mute:
                layers.append(entry)
                layer_names.append(layer.name)
                key_frames.append([])
            continue
        if layer.kind != M.OVERSKETCH:  # (the only other kind is the base)
            updated.append(layer)
            continue
        obj, gp_lay = _layer_of(motion, layer)
        keys, dropped = M.keys_of_layer(layer, compat.stroke_frames(obj, gp_lay))
        for frame in dropped:
            notes.append(f"dropped the settings of the key at frame {frame} of layer {layer.name!r}: its keyframe "
                         "is gone")
        if layer.mute:
            updated.append(replace(layer, keys=keys))
            continue
        where_layer = f"layer {layer.name!r} of motion {motion.name!r}"
        core_keys = []
        for k, key in enumerate(keys):
            if not frames[0] <= key.frame <= frames[1]:
                raise BakeError(f"the key at frame {key.frame} of {where_layer} lies outside the motion's frames "
                                f"{frames[0]}-{frames[1]}: move its keyframe inside them, or widen the motion's range")
            if key.time == "curve" and use_keys:
                raise BakeError(f"the key at frame {key.frame} of {where_layer} takes its time from the curve, but "
                                "the motion's base is key lines: set its time to its frame")
            points_ws, _ = compat.read_keyframe_stroke(obj, gp_lay, key.frame)
            if len(points_ws) < 2:
                raise BakeError(f"the key at frame {key.frame} of {where_layer} has {len(points_ws)} point"
                                f"{'' if len(points_ws) == 1 else 's'}: at least 2 are needed")
            camera_ws = world_matrices(scene, [key.frame], cam)[0][0]
            check_in_front(cam, camera_ws[None], [key.frame], points_ws,
                           f"the key at frame {key.frame} of {where_layer}")
            warnings += view_warnings(scene, cam, camera_ws[None], points_ws,
                                      f"the key at frame {key.frame} of {where_layer}", [key.frame],
                                      noun="an over-sketched key")
            entry = {"t": time_of(key.frame), "time": "given" if key.time == "frame" else "curve",
                     "points_ws": points_ws, "world_from_camera": camera_ws, "relative": key.relative,
                     "before": None if key.before is None else key.before / span,
                     "after": None if key.after is None else key.after / span}
            if key.relative and key.reference is not None:
                entry.update(_reference_entry(key.reference))
            elif not key.relative and key.reference is not None:
                keys[k] = replace(key, reference=None)  # made absolute: made relative again, it takes a new one
            core_keys.append(entry)
        # A relative key's reference is taken at its first bake, and kept with the motion from here
        # on (rounded as the file keeps it, so this bake and every later one read the same): the line
        # underneath it at its time (a time from the curve too), with the layers below and the keys
        # of its layer before it applied. Keys of the layer still without one count as absolute there
        # (taken in frame order: the keys after it in time do not count).
        for k, key in enumerate(keys):
            if not (key.relative and key.reference is None):
                continue
            probe = [dict(e, relative=False) if e["relative"] and "reference_vp" not in e else e for e in core_keys]
            reference = _reference(rig, base, layers + [{"kind": "sketch", "keys": probe}], len(layers), k,
                                   _frame_of(frames, key.frame), default_span)
            key = keys[k] = replace(key, reference=reference)
            core_keys[k].update(_reference_entry(reference))
            notes.append(f"took the reference of the relative key at frame {key.frame} of layer {layer.name!r}")
        updated.append(replace(layer, keys=keys))
        layers.append({"kind": "sketch", "keys": core_keys})
        layer_names.append(layer.name)
        key_frames.append([key.frame for key in keys])

    return Gathered(motion=replace(motion, layers=updated), arm=arm, cam=cam, gp=gp, names=names, common=common,
                    frames=frames, inherit_scale=inherit_scale, rig=rig, base=base, layers=layers,
                    layer_names=layer_names, key_frames=key_frames, default_span=default_span,
                    key_tolerance=s.tolerance if s.keys == "sparse" else None, use_keys=use_keys, where=where,
                    points=points_count, notes=notes, range_why=range_why, warnings=warnings, controls=mapping,
                    connected=connected_line, spine=spine_line if spine_line is not None else neck_line, curl=tail_line, secondaries=secondaries)


def _curve_timed(rig, base, layer, frames, use_keys, motion_name):
    """A twist layer's cans with those at points of the space-time curve given the frame at which the
    body's middle passes there (the core's path-following timing), in (frame, s) order."""
    import spacetime_sketch_native as native
    timed = [can for can in layer.cans if can.u is not None]
    if use_keys:
        raise BakeError(f"the can at {timed[0].s:g} of the twist layer {layer.name!r} of motion {motion_name!r} is "
                        f"timed by a point of the space-time curve, but the motion's base is key lines: time it "
                        "by a frame")
    times = iter(native.times_at_curve_points(rig, base, [float(c.u) for c in timed]))
    out = [replace(can, frame=float(frames[0] + next(times) * (frames[1] - frames[0]))) if can.u is not None else can
           for can in layer.cans]
    return sorted(out, key=lambda c: (c.frame, c.s))


def _wave_entry(scene, cam, motion, layer, frames, warnings):
    """A wave layer as the core takes it, and the layer brought up to date: its stroke is the last
    of its keyframe (the only keyframe with a stroke when it has none yet, or the one it had is
    gone: redrawn on another frame), seen through the motion's camera at that frame. (None, layer)
    for a layer made without a stroke that still has none."""
    obj, gp_lay = _layer_of(motion, layer)
    where = f"the wave of layer {layer.name!r} of motion {motion.name!r}"
    frame = layer.frame
    if frame is None or compat.read_keyframe_stroke(obj, gp_lay, frame) is None:
        drawn = [f for f in compat.stroke_frames(obj, gp_lay)]
        if not drawn and frame is None:
            return None, layer  # (a layer just made: its wave is still to be drawn)
        if len(drawn) != 1:
            raise BakeError(f"{where} was drawn at frame {frame}, which holds no stroke now, and its Grease Pencil "
                            f"layer {gp_lay.name!r} has {len(drawn)} keyframes with strokes: keep the wave on one "
                            "keyframe")
        frame = int(drawn[0])
        layer = replace(layer, frame=frame)
    points_ws, _ = compat.read_keyframe_stroke(obj, gp_lay, frame)
    if len(points_ws) < 2:
        raise BakeError(f"{where} has {len(points_ws)} point{'' if len(points_ws) == 1 else 's'}: at least 2 are "
                        "needed")
    camera_ws = world_matrices(scene, [frame], cam)[0][0]
    check_in_front(cam, camera_ws[None], [frame], points_ws, where)
    warnings += view_warnings(scene, cam, camera_ws[None], points_ws, where, [frame], noun="the wave")
    w = layer.wave
    entry = {"kind": "wave", "points_ws": points_ws, "world_from_camera": camera_ws,
             "cycles": float(M.wave_cycles(w, frames)), "travel": w.travel.replace("-", "_"),
             "amplitude": float(w.amplitude)}
    influence = M.wave_influence(w, frames)
    if influence is not None:
        entry["influence"] = np.array(influence, dtype=np.float64)
    return entry, layer


def _reference(rig, base, layers, layer, key, frame, default_span):
    """The line underneath key `key` of layer `layer` (the core's line_under) as a relative key keeps
    it: [(s, x, y)] at the body line's joints' parameters, where every bake asks the line (asked
    there, not resampled: in polar form the line at a parameter depends on the parameters asked
    with it), and at the evenly spaced grid's between them; rounded as the file keeps them."""
    import spacetime_sketch_native as native
    joints = native.joint_parameters(rig)
    grid = np.linspace(0.0, 1.0, M.REFERENCE_GRID)
    grid = grid[np.abs(grid[:, None] - joints[None, :]).min(axis=1) > 1e-6]  # (apart after rounding)
    at_joints, between = (native.line_under(rig, base, layers, layer=layer, key=key, s=s, frame=frame,
                                            default_span=default_span) for s in (joints, grid))
    s = np.concatenate([joints, grid])
    order = np.argsort(s, kind="stable")
    s, points = s[order].astype(np.float32), np.concatenate([at_joints, between])[order].astype(np.float32)
    s[0], s[-1] = 0.0, 1.0
    return [(float(a), float(x), float(y)) for a, (x, y) in zip(s, points)]


def _reference_entry(reference):
    """A kept reference as the core takes it."""
    r = np.array(reference, dtype=np.float64)
    return {"reference_s": r[:, 0], "reference_vp": r[:, 1:]}
