# SPDX-License-Identifier: GPL-3.0-or-later
"""The path-following bake, Blender side: gather the scene into arrays, run the core, write keys.

Nothing in the file is changed until the core has solved every frame: bad input raises BakeError
with one line and leaves the file as it was.
"""

from dataclasses import dataclass

import bpy
import numpy as np

from . import compat
from .chain import check_frames, resolve_chain
from .errors import BakeError
from .keys import replace_keys


@dataclass
class BakeRequest:
    stroke: str                 # Grease Pencil object name
    armature: str               # armature object name
    root: str                   # root bone name
    tip: str                    # tip bone name
    camera: str = ""            # camera object name; "" = the scene's camera
    frames: tuple = None        # (start, end), both included; None = the scene's range
    timing: str = "pen"         # "pen" (when usable), "index", or "arc" (arc length: uniform stretch)
    lines: str = "auto"         # "curve", "keys", or "auto": keys when the layer has 2+ keyframes with strokes
    stretch: float = 1.0        # 1 as drawn, 0 rigid, > 1 exaggerated (curves)
    max_stretch: float = None   # clamp of the stretch ratio (>= 1), None: no clamp
    behavior: str = "auto"      # curves: "auto" (by the stroke's features), "path", "bounce", "roll"
    joints: str = "length"      # joints along the line: "length" (by rest length) or "even"


@dataclass
class BakeSummary:
    armature: str
    chain: list
    stroke: str
    stroke_where: str
    points: int
    frames: tuple
    keys: int
    timing: str
    body_ratio: float
    fallbacks: int
    changed_settings: dict      # {"setting=value": [bone names]}
    parts: list = None          # curves: [{"behavior", "frames": (first, last), "u": (begin, end)}]
    contacts: list = None       # bounces: [{"frame", "u", "duration_frames", "point_view_plane"}]
    cusps: int = 0
    loops: int = 0

    def report(self):
        """A dict for --report: what was baked, and what was found where."""
        return {"armature": self.armature, "chain": self.chain, "stroke": self.stroke,
                "stroke_where": self.stroke_where, "points": self.points, "frames": list(self.frames),
                "keys_written": self.keys, "timing": self.timing, "body_ratio": self.body_ratio,
                "fallbacks": self.fallbacks, "changed_settings": self.changed_settings,
                "parts": self.parts or [], "contacts": self.contacts or [],
                "cusps_found": self.cusps, "loops_found": self.loops}

    def line(self):
        text = (f"baked {len(self.chain)} bone{'s' if len(self.chain) != 1 else ''} "
                f"({self.chain[0]}..{self.chain[-1]}) of {self.armature!r} along {self.stroke!r} "
                f"({self.points} points, {self.timing}) over frames {self.frames[0]}-{self.frames[1]}: "
                f"{self.keys} keys")
        if self.body_ratio:
            text += f", body ratio b={self.body_ratio:.3f}"
        if self.fallbacks:
            text += f", {self.fallbacks} bone-frames seen end-on kept unswung"
        if self.parts:
            described = []
            for part in self.parts:
                text_part = f"{part['behavior']} {part['frames'][0]:g}-{part['frames'][1]:g}"
                hops = [c for c in self.contacts or [] if part['frames'][0] <= c['frame'] <= part['frames'][1]]
                if part["behavior"] == "bounce":
                    text_part += f" ({len(hops)} contacts)"
                described.append(text_part)
            text += "; " + ", ".join(described)
        for setting, bones in self.changed_settings.items():
            names = bones[0] if len(bones) == 1 else f"{bones[0]}..{bones[-1]}"
            text += f"; set {setting} on {len(bones)} bone{'s' if len(bones) != 1 else ''} ({names})"
        return text


def _object(name, kind, label):
    obj = bpy.data.objects.get(name)
    if obj is None:
        raise BakeError(f"there is no object named {name!r} (the {label})")
    if obj.type != kind:
        raise BakeError(f"object {name!r} is a {obj.type.lower()}, not a {kind.lower()} (the {label})")
    return obj


def _animated(obj):
    """Whether obj's world matrix may change over time (animation, drivers, constraints, parents)."""
    while obj is not None:
        if obj.animation_data is not None or len(obj.constraints):
            return True
        obj = obj.parent
    return False


def _camera_matrices(scene, camera, frame_numbers):
    """len(frame_numbers) x 4 x 4 world-from-camera matrices (scale removed, as Blender's view does)."""
    if not _animated(camera):
        m = np.array(camera.matrix_world.normalized(), dtype=np.float64)
        return np.repeat(m[None], len(frame_numbers), axis=0)
    current = scene.frame_current, scene.frame_subframe
    out = []
    try:
        for f in frame_numbers:
            scene.frame_set(int(f))
            out.append(np.array(camera.matrix_world.normalized(), dtype=np.float64))
    finally:
        scene.frame_set(current[0], subframe=current[1])
    return np.array(out)


def bake(context, request):
    """Runs one bake; returns a BakeSummary. Raises BakeError on bad input, before writing."""
    import spacetime_sketch_native as native

    scene = context.scene
    gp = _object(request.stroke, 'GREASEPENCIL', "stroke")
    arm = _object(request.armature, 'ARMATURE', "armature")
    if request.camera:
        cam = _object(request.camera, 'CAMERA', "camera")
    else:
        cam = scene.camera
        if cam is None:
            raise BakeError(f"scene {scene.name!r} has no camera: set one or pass --camera")
    if cam.type != 'CAMERA':
        raise BakeError(f"the scene's camera {cam.name!r} is not a camera object")
    if cam.data.type not in {'PERSP', 'ORTHO'}:
        raise BakeError(f"camera {cam.name!r} is panoramic: only perspective and orthographic cameras are supported")
    if arm.mode == 'EDIT':
        raise BakeError(f"armature {arm.name!r} is in edit mode: leave edit mode first")
    frames = tuple(request.frames) if request.frames else (scene.frame_start, scene.frame_end)
    check_frames(*frames)

    bones = arm.data.bones
    names = resolve_chain({b.name: (b.parent.name if b.parent else None) for b in bones},
                          request.root, request.tip, f"armature {arm.name!r}")
    chain = [bones[n] for n in names]
    for bone in chain[1:]:
        if not bone.use_inherit_rotation:
            raise BakeError(f"bone {bone.name!r} does not inherit its parent's rotation: not supported yet")
    root = chain[0]
    if root.parent is not None and root.use_connect:
        raise BakeError(f"root bone {root.name!r} is connected to its parent {root.parent.name!r}, so it cannot "
                        "travel along the stroke: pick a root bone that is not connected")

    keys, layer_name = compat.read_key_lines(gp) if request.lines != "curve" else ([], "")
    use_keys = request.lines == "keys" or (request.lines == "auto" and len(keys) >= 2)
    if use_keys and not keys:
        raise BakeError(f"layer {layer_name!r} of {gp.name!r} has no stroke on any keyframe")

    rest_as = np.array([np.array(b.matrix_local) for b in chain], dtype=np.float64)
    if root.parent is not None:
        parent_pose = np.array(arm.pose.bones[root.parent.name].matrix, dtype=np.float64)
        parent_rest = np.array(root.parent.matrix_local, dtype=np.float64)
    else:
        parent_pose = parent_rest = np.eye(4)
    # The stretch of a bone must not pass down the chain: children solve their own.
    inherit_full = [root.inherit_scale == 'FULL'] + [False] * (len(chain) - 1)
    rig = dict(rest_as=rest_as, length=np.array([b.length for b in chain]), inherit_scale=inherit_full,
               root_parent_pose_as=parent_pose, root_parent_rest_as=parent_rest,
               world_from_armature=np.array(arm.matrix_world, dtype=np.float64),
               world_from_camera=_camera_matrices(scene, cam, range(frames[0], frames[1] + 1)),
               orthographic=cam.data.type == 'ORTHO', even_joints=request.joints == "even")
    try:
        if use_keys:
            for frame, points in keys:
                if len(points) < 2:
                    raise BakeError(f"the key line at frame {frame} of {gp.name!r} has {len(points)} point"
                                    f"{'' if len(points) == 1 else 's'}: at least 2 are needed")
            key_frames = np.array([f for f, _ in keys], dtype=np.float64)
            result = native.bake_keyframed(
                keys_ws=[p for _, p in keys], key_t=(key_frames - frames[0]) / (frames[1] - frames[0]),
                key_world_from_camera=_camera_matrices(scene, cam, key_frames), **rig)
            points_count = sum(len(p) for _, p in keys)
            where = f"layer {layer_name!r}, {len(keys)} key line{'s' if len(keys) != 1 else ''} at frames " + \
                ", ".join(str(int(f)) for f in key_frames)
            timing = "keyframed lines"
        else:
            points_ws, delta_time, where = compat.read_stroke(gp, scene.frame_current)
            if len(points_ws) < 2:
                raise BakeError(f"the stroke of {gp.name!r} ({where}) has {len(points_ws)} point"
                                f"{'' if len(points_ws) == 1 else 's'}: at least 2 are needed")
            result = native.bake_path_following(
                stroke_ws=points_ws, delta_time=delta_time, use_pen_timing=request.timing == "pen",
                arc_length=request.timing == "arc",
                stretch_exaggeration=request.stretch, behavior=request.behavior,
                max_stretch=float("inf") if request.max_stretch is None else request.max_stretch, **rig)
            points_count = len(points_ws)
            timing = f"{result['timing_source']} timing"
    except ValueError as exc:
        raise BakeError(str(exc)) from None

    # Everything is solved: from here on the file changes.
    changed = {}
    if root.parent is not None and root.inherit_scale not in {'FULL', 'NONE'}:
        changed.setdefault("inherit_scale=FULL", []).append(root.name)
        root.inherit_scale = 'FULL'
    for bone in chain[1:]:
        if bone.inherit_scale != 'NONE':
            bone.inherit_scale = 'NONE'
            changed.setdefault("inherit_scale=NONE", []).append(bone.name)
    key_count = write_chain_keys(arm, gp.name, chain, frames, result, changed)

    def frame_at(t):  # the DLOA's time t in [0, 1] as a frame of the range (rounded to 0.1)
        return round(frames[0] + t * (frames[1] - frames[0]), 1)

    parts = [{"behavior": p["behavior"], "frames": (frame_at(p["t_begin"]), frame_at(p["t_end"])),
              "u": (p["u_begin"], p["u_end"])} for p in result.get("parts", [])]
    contacts = [{"frame": frame_at(c["t"]), "u": c["u"],
                 "duration_frames": round(c["duration"] * (frames[1] - frames[0]), 2),
                 "point_view_plane": list(c["point_vp"])} for c in result.get("contacts", [])]
    return BakeSummary(armature=arm.name, chain=names, stroke=gp.name, stroke_where=where,
                       points=points_count, frames=frames, keys=key_count, timing=timing,
                       body_ratio=result["body_ratio"],
                       fallbacks=result["fallbacks"], changed_settings=changed, parts=parts, contacts=contacts,
                       cusps=len(result.get("cusps", [])), loops=len(result.get("loops", [])))


def write_chain_keys(arm, stroke_name, chain, frames, result, changed):
    """Writes the solved channels as F-curve keys; returns how many keys were written."""
    action, slot = compat.ensure_action(arm, f"{stroke_name}Action")
    channels = compat.Channels(action, slot)
    frame_numbers = np.arange(frames[0], frames[1] + 1, dtype=np.float64)
    keys = 0
    for i, bone in enumerate(chain):
        pose_bone = arm.pose.bones[bone.name]
        if pose_bone.rotation_mode != 'QUATERNION':
            changed.setdefault("rotation_mode=QUATERNION", []).append(bone.name)
            pose_bone.rotation_mode = 'QUATERNION'
        columns = [("rotation_quaternion", result["rotation"][:, i, :]), ("scale", result["scale"][:, i, :])]
        if not bone.use_connect:
            columns.append(("location", result["location"][:, i, :]))
        for prop, data in columns:
            path = pose_bone.path_from_id(prop)
            for index in range(data.shape[1]):
                fc = channels.ensure(path, index, bone.name)
                replace_keys(fc, frame_numbers, data[:, index])
                keys += len(frame_numbers)
    return keys
