# SPDX-License-Identifier: GPL-3.0-or-later
"""The path-following bake, Blender side: gather the scene into arrays, run the core, write keys.

Bad input raises BakeError with one line and leaves the file as it was. What this module checks, it
checks before anything is made. The core then checks the rest and solves the frames on a
background thread while the action, F-curves and keys are made here (ChainKeys); the solved
values are written once it is done. Should the core refuse the input or its solve fail, all that
was made is taken back (compat.discard) before BakeError is raised.
"""

from dataclasses import dataclass

import bpy
import numpy as np

from . import compat
from .chain import check_frames, resolve_body_line
from .errors import BakeError
from .keys import BezierKeys, LinearKeys, replace_keys_bezier_many, replace_keys_many
from .rig_safety import check_untouched


@dataclass
class BakeRequest:
    stroke: str                 # Grease Pencil object name
    armature: str               # armature object name
    root: str                   # the body line's first end bone
    tip: str                    # its last end bone (below root, above it, or anywhere in the tree)
    camera: str = ""            # camera object name; "" = the scene's camera
    frames: tuple = None        # (start, end), both included; None = the scene's range
    timing: str = "pen"         # "pen" (when usable), "index", or "arc" (arc length: uniform stretch)
    lines: str = "auto"         # "curve", "keys", or "auto": keys when the layer has 2+ keyframes with strokes
    stretch: float = 1.0        # 1 as drawn, 0 rigid, > 1 exaggerated (curves)
    max_stretch: float = None   # clamp of the stretch ratio (>= 1), None: no clamp
    behavior: str = "auto"      # curves: "auto" (by the stroke's features), "path", "bounce", "roll"
    joints: str = "length"      # joints along the line: "length" (by rest length) or "even"
    stretch_mode: str = "stretch"  # bones: "stretch" along the bone, "volume" preserving, "rigid" (depth solved)
    inherit_stretch: bool = False  # keep the rig's Inherit Scale (children inherit the stretch); else set None
    keys: str = "dense"         # "dense": a key on every frame (exact); "sparse": Bezier keys within tolerance
    tolerance: float = 0.002    # sparse keys: the joints' largest drift on screen, over the line's length
    allow_bones: tuple = ()     # bones to key even though the rig moves them itself (rig_safety)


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
    stretch_mode: str = "stretch"
    out_of_reach: int = 0       # rigid mode: bone-frames whose part of the line was beyond reach
    common: str = ""            # the common ancestor the solve went outward from
    # The core's solution, for checks and tools (not in the report): per frame of the range.
    key_frames: int = 0         # sparse keys: how many key frames (each bone channel has one key on each)
    key_error: float = 0.0      # sparse keys: the largest drift of a joint on screen over the line's length
    joint_bones: list = None    # [(bone name, "head" | "tail")] per joint of the line, in line order
    joints_as: object = None    # numpy (F, J, 3): solved joints, armature space
    targets_vp: object = None   # numpy (F, J, 2): the line's targets in the camera's view plane
    line_vp: object = None      # curves: numpy (M, 2): the line followed, in the first frame's view plane
    line_corners: list = None   # curves: the stroke samples that line keeps as corners

    def report(self):
        """A dict for --report: what was baked, and what was found where."""
        return {"armature": self.armature, "chain": self.chain, "stroke": self.stroke,
                "stroke_where": self.stroke_where, "points": self.points, "frames": list(self.frames),
                "keys_written": self.keys, "timing": self.timing, "body_ratio": self.body_ratio,
                "fallbacks": self.fallbacks, "changed_settings": self.changed_settings,
                "parts": self.parts or [], "contacts": self.contacts or [],
                "cusps_found": self.cusps, "loops_found": self.loops, "stretch_mode": self.stretch_mode,
                "common_ancestor": self.common, "out_of_reach": self.out_of_reach,
                "key_frames": self.key_frames or (self.frames[1] - self.frames[0] + 1),
                "key_error": self.key_error}

    def line(self):
        text = (f"baked {len(self.chain)} bone{'s' if len(self.chain) != 1 else ''} "
                f"({self.chain[0]}..{self.chain[-1]}) of {self.armature!r} along {self.stroke!r} "
                f"({self.points} points, {self.timing}) over frames {self.frames[0]}-{self.frames[1]}: "
                f"{self.keys} keys")
        if self.key_frames:
            text += f" (sparse: {self.key_frames} key frames, drift {self.key_error:.2g} of the line)"
        if self.body_ratio:
            text += f", body ratio b={self.body_ratio:.3f}"
        if self.fallbacks:
            text += f", {self.fallbacks} bone-frames seen end-on kept unswung"
        if self.out_of_reach:
            text += f", {self.out_of_reach} bone-frames out of reach (rigid) pointed at the line"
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


def _world_matrices(scene, frame_numbers, *objects):
    """For each object, len(frame_numbers) x 4 x 4 world matrices, one per frame (the scene is
    stepped through the frames only when one of them may move). Cameras lose their scale, as
    Blender's view does."""
    def matrix(obj):
        m = obj.matrix_world.normalized() if obj.type == 'CAMERA' else obj.matrix_world
        return np.array(m, dtype=np.float64)
    if not any(_animated(obj) for obj in objects):
        return [np.repeat(matrix(obj)[None], len(frame_numbers), axis=0) for obj in objects]
    current = scene.frame_current, scene.frame_subframe
    out = [[] for _ in objects]
    try:
        for f in frame_numbers:
            scene.frame_set(int(f))
            for k, obj in enumerate(objects):
                out[k].append(matrix(obj))
    finally:
        scene.frame_set(current[0], subframe=current[1])
    return [np.array(m) for m in out]


def _check_in_front(cam, world_from_camera, frame_numbers, points_ws, what):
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


def _core_message(message, cam):
    """The core's message, with the camera named where it is the camera's doing."""
    if "camera's plane" in message:
        return (f"{message} (camera {cam.name!r}): move the camera so that the stroke and the armature are "
                "in front of it")
    return message


def bake(context, request):
    """Runs one bake; returns a BakeSummary. Raises BakeError on bad input, leaving the file as it was."""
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
    check_frames(*frames, scene_range=(scene.frame_start, scene.frame_end))
    compat.scene_to_action(arm)(np.arange(frames[0], frames[1] + 1.0))  # NLA tweak mode: keyable there?

    bones = arm.data.bones
    names, common = resolve_body_line({b.name: (b.parent.name if b.parent else None) for b in bones},
                                      request.root, request.tip, f"armature {arm.name!r}")
    check_untouched(arm, names, request.allow_bones)  # before anything is made or changed
    chain = [bones[n] for n in names]
    ancestor = chain[common]

    if request.lines == "curve" or (request.lines == "auto" and compat.key_frame_count(gp) < 2):
        keys, layer_name = [], ""  # (auto: key lines need two keyframes; no need to read one)
    else:
        keys, layer_name = compat.read_key_lines(gp)
    use_keys = request.lines == "keys" or (request.lines == "auto" and len(keys) >= 2)
    if use_keys and not keys:
        raise BakeError(f"layer {layer_name!r} of {gp.name!r} has no stroke on any keyframe")

    line = _line_arrays(bones, names)
    rest_as = line["matrix_local"]
    if ancestor.parent is not None:
        parent_pose = np.array(arm.pose.bones[ancestor.parent.name].matrix, dtype=np.float64)
        parent_rest = np.array(ancestor.parent.matrix_local, dtype=np.float64)
    else:
        parent_pose = parent_rest = np.eye(4)
    # A bone's stretch must not pass down the line unless the user wants it: the children (every
    # line bone but the common ancestor) get Inherit Scale None when the file is written.
    inherit_scale = [mode if (k == common or request.inherit_stretch) else 'NONE'
                     for k, mode in enumerate(line["inherit_scale"])]
    frame_numbers = range(frames[0], frames[1] + 1)
    world_from_camera, world_from_armature = _world_matrices(scene, frame_numbers, cam, arm)
    rig = dict(rest_as=rest_as, length=line["length"], inherit_scale=inherit_scale,
               inherit_rotation=line["use_inherit_rotation"].tolist(),
               local_location=line["use_local_location"].tolist(),
               connected=[_connected(b) for b in chain], common=common,
               root_parent_pose_as=parent_pose, root_parent_rest_as=parent_rest,
               world_from_armature=world_from_armature, world_from_camera=world_from_camera,
               orthographic=cam.data.type == 'ORTHO', even_joints=request.joints == "even",
               bone_stretch=request.stretch_mode,
               key_tolerance=request.tolerance if request.keys == "sparse" else None)
    try:
        if use_keys:
            for frame, points in keys:
                if len(points) < 2:
                    raise BakeError(f"the key line at frame {frame} of {gp.name!r} has {len(points)} point"
                                    f"{'' if len(points) == 1 else 's'}: at least 2 are needed")
            key_frames = np.array([f for f, _ in keys], dtype=np.float64)
            key_cameras = _world_matrices(scene, key_frames, cam)[0]
            for (frame, points), camera_ws in zip(keys, key_cameras):
                _check_in_front(cam, camera_ws[None], [frame], points, f"the key line at frame {frame} of {gp.name!r}")
            pending = native.bake_keyframed(
                keys_ws=[p for _, p in keys], key_t=(key_frames - frames[0]) / (frames[1] - frames[0]),
                key_world_from_camera=key_cameras, background=True, check_first=False, **rig)
            points_count = sum(len(p) for _, p in keys)
            where = f"layer {layer_name!r}, {len(keys)} key line{'s' if len(keys) != 1 else ''} at frames " + \
                ", ".join(str(int(f)) for f in key_frames)
            timing = "keyframed lines"
        else:
            points_ws, delta_time, where = compat.read_stroke(gp, scene.frame_current)
            if len(points_ws) < 2:
                raise BakeError(f"the stroke of {gp.name!r} ({where}) has {len(points_ws)} point"
                                f"{'' if len(points_ws) == 1 else 's'}: at least 2 are needed")
            _check_in_front(cam, rig["world_from_camera"], range(frames[0], frames[1] + 1), points_ws,
                            f"the stroke of {gp.name!r}")
            pending = native.bake_path_following(
                stroke_ws=points_ws, delta_time=delta_time, use_pen_timing=request.timing == "pen",
                arc_length=request.timing == "arc",
                stretch_exaggeration=request.stretch, behavior=request.behavior,
                max_stretch=float("inf") if request.max_stretch is None else request.max_stretch,
                background=True, check_first=False, **rig)
            points_count = len(points_ws)
    except ValueError as exc:
        raise BakeError(_core_message(str(exc), cam)) from None

    # The core checks the rest of the input and solves the frames meanwhile: the F-curves and keys
    # are made now, and taken back should it refuse the input or its solve fail.
    keys_out = ChainKeys(arm, gp.name, chain, common, frames, sparse=request.keys == "sparse")
    try:
        if request.keys == "sparse":  # while the key fit runs: the flat channels' keys, and the others' made
            keys_out.write_constant(*pending.constant_channels())
            keys_out.make_sparse()
        result = pending.result()
    except ValueError as exc:
        keys_out.discard()
        raise BakeError(_core_message(str(exc), cam)) from None
    except BaseException:
        keys_out.discard()
        raise
    if not use_keys:
        timing = f"{result['timing_source']} timing"
    changed = {}
    for k, bone in enumerate(chain):
        if bone.inherit_scale != inherit_scale[k]:
            bone.inherit_scale = inherit_scale[k]
            changed.setdefault(f"inherit_scale={inherit_scale[k]}", []).append(bone.name)
    key_count = keys_out.write(result, changed)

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
                       cusps=len(result.get("cusps", [])), loops=len(result.get("loops", [])),
                       stretch_mode=request.stretch_mode, out_of_reach=result["out_of_reach"],
                       common=names[common],
                       joint_bones=[(names[b], end) for b, end in result["joint_bones"]],
                       joints_as=result["joints_as"], targets_vp=result["targets_vp"],
                       line_vp=result.get("line_vp"), line_corners=result.get("line_corners"),
                       key_frames=len(result["sparse"]["frames"]) if "sparse" in result else 0,
                       key_error=result["sparse"]["max_error"] if "sparse" in result else 0.0)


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


_ENUMS = {}


def _enum_identifiers(struct, prop):
    """{value: identifier} of an enum property of a Blender type (read once)."""
    key = (struct, prop)
    if key not in _ENUMS:
        _ENUMS[key] = {item.value: item.identifier for item in struct.bl_rna.properties[prop].enum_items}
    return _ENUMS[key]


def _pose_arrays(arm, names):
    """The line's pose bones' base data paths (pose.bones["name"], escaped), their location
    values (n x 3) and rotation modes (n identifiers), read in bulk from every pose bone."""
    pose_bones = arm.pose.bones
    row_of = {name: k for k, name in enumerate(pose_bones.keys())}
    rows = [row_of[name] for name in names]
    location = np.empty(3 * len(row_of), np.float32)
    pose_bones.foreach_get("location", location)
    modes = np.empty(len(row_of), np.uint8)
    pose_bones.foreach_get("rotation_mode", modes)
    identifiers = _enum_identifiers(bpy.types.PoseBone, "rotation_mode")
    paths = [f'pose.bones["{bpy.utils.escape_identifier(name)}"]' for name in names]
    return paths, location.reshape(-1, 3)[rows], [identifiers[int(modes[r])] for r in rows]


def _connected(bone):
    """Whether the bone's head is held at its parent's tail (its location does not move it there)."""
    return bone.use_connect and bone.parent is not None


def _moves(chain, common, index, has_location):
    """Whether bone `index` of the line needs location keys: never when connected; the common
    ancestor when it is free to move; any other free bone where a location of its own
    (has_location: keys, or a value) would pull its head off the line. None: it depends on the
    solve (the bone needs them where its solved location leaves its rest place; _moves_in)."""
    bone = chain[index]
    if _connected(bone):
        return False
    if index == common or has_location:
        return True
    return None


def _moves_in(chain, result, index):
    size = sum(b.length for b in chain)
    return bool(np.abs(result["location"][:, index, :]).max() > 1e-7 * size)


class ChainKeys:
    """A bake's keys in two steps. ChainKeys(...) makes, before the solve's result is known, what
    does not depend on it: the action and slot, the F-curves (grouped per bone), and for dense keys
    the keys themselves (LINEAR, one per frame, keys.LinearKeys). write(result, changed) then puts
    the solved values in place (one key per frame, or the sparse Bezier keys) and sets the bones'
    rotation mode. discard() instead takes back everything made (a solve that failed)."""

    def __init__(self, arm, stroke_name, chain, common, frames, sparse):
        self.made = []
        try:
            self._make(arm, stroke_name, chain, common, frames, sparse)
        except BaseException:
            self.discard()
            raise

    def _make(self, arm, stroke_name, chain, common, frames, sparse):
        self._arm, self._chain, self._frames, self._sparse = arm, chain, frames, sparse
        action, slot, self._to_action = compat.key_target(arm, f"{stroke_name}Action", self.made)
        self._channels = compat.Channels(action, slot, self.made)
        self._fcurves, self._columns = [], []  # the F-curves written, and (result name, bone, component) of each
        self._maybe_location = []  # bones whose location keys depend on the solve
        self._paths, location, self._rotation_modes = _pose_arrays(arm, [b.name for b in chain])
        for i, base in enumerate(self._paths):
            location_path = base + ".location"
            has_location = bool(location[i].any()) or any(self._channels.get(location_path, k) for k in range(3))
            props = [("rotation_quaternion", "rotation", 4), ("scale", "scale", 3)]
            moves = _moves(chain, common, i, has_location)
            if moves:
                props.append(("location", "location", 3))
            elif moves is None:
                self._maybe_location.append(i)
            for prop, name, width in props:
                self._add_channel(base + "." + prop, name, i, width)
        self._linear = None
        self._early = set()  # sparse: F-curves whose keys write_constant wrote
        self._bezier = None  # sparse: the keys make_sparse made
        if not sparse:
            action_frames = self._to_action(np.arange(frames[0], frames[1] + 1, dtype=np.float64))
            if (np.diff(action_frames) > 0).all():  # else (a reversed strip) written in write()
                self._linear = LinearKeys(self._fcurves, action_frames, self.made)

    def _add_channel(self, path, name, i, width):
        for index in range(width):
            self._fcurves.append(self._channels.ensure(path, index, self._chain[i].name))
            self._columns.append((name, i, index))

    def discard(self):
        compat.discard(self.made)

    def _flat_columns(self):
        """Per F-curve made, its column in the result's (F, n x 10) channel block."""
        offsets = {"rotation": 0, "scale": 4, "location": 7}
        return [10 * i + offsets[name] + index for name, i, index in self._columns]

    def write_constant(self, constant, value):
        """Sparse keys, before the key fit is done: every channel that keeps one value over the
        range (constant, value: per column of the result's channel block) and whose F-curve has
        no keys gets its two LINEAR keys at the range's ends now (noted in made)."""
        frames = self._frames
        if not self._sparse or frames[1] - frames[0] < 2:
            return
        columns = self._flat_columns()
        picked = [c for c, fc in enumerate(self._fcurves) if constant[columns[c]] and not len(fc.keyframe_points)]
        if not picked:
            return
        ends = np.sort(self._to_action(np.array(frames, dtype=np.float64)))
        values = np.repeat(np.asarray(value)[[columns[c] for c in picked]][:, None], 2, axis=1)
        LinearKeys([self._fcurves[c] for c in picked], ends, self.made).write(values)
        self._early = set(picked)

    def make_sparse(self):
        """Sparse keys, while the key fit runs: the other key-less F-curves get as many keys as the
        fit starts from (a key every 16 frames, and the ends: fit_bake_keys' seeds), with ALIGNED
        handles; write() adds keys where the fit needed more (noted in made)."""
        frames = self._frames[1] - self._frames[0] + 1
        if not self._sparse or frames < 3:
            return
        seeds = 2 + len(range(16, frames - 8, 16))
        self._bezier = BezierKeys([fc for c, fc in enumerate(self._fcurves) if c not in self._early], seeds, self.made)

    def write(self, result, changed):
        """Writes the solved channels; returns how many keys were written."""
        self.made = []  # kept from here on, whatever happens
        chain, frames = self._chain, self._frames
        for bone, mode in zip(chain, self._rotation_modes):
            if mode != 'QUATERNION':
                changed.setdefault("rotation_mode=QUATERNION", []).append(bone.name)
                self._arm.pose.bones[bone.name].rotation_mode = 'QUATERNION'
        prepared = len(self._fcurves)
        for i in self._maybe_location:
            if _moves_in(chain, result, i):
                self._add_channel(self._paths[i] + ".location", "location", i, 3)
        fcurves, columns = self._fcurves, self._columns
        sparse = result.get("sparse")
        if sparse is None:
            key_frames = np.arange(frames[0], frames[1] + 1, dtype=np.float64)
        else:
            key_frames = frames[0] + sparse["frames"].astype(np.float64)
        # The action's own frames (NLA tweak mode: the strip's time), increasing (a reversed strip
        # reverses the keys and swaps their handles).
        action_frames = self._to_action(key_frames)
        order = np.argsort(action_frames, kind="stable")
        identity = bool((order == np.arange(len(order))).all())
        if sparse is not None:
            # Handles lie beyond the first and last keys, maybe outside the strip: they take the
            # keys' time map (affine within the repeat the keys are in), not a check of the strip's range.
            if len(key_frames) > 1:
                rate = (action_frames[-1] - action_frames[0]) / (key_frames[-1] - key_frames[0])
            else:
                rate = 1.0

            def handle_frames(offsets):
                return (action_frames[0] + rate * (frames[0] + offsets - key_frames[0]))[order]
            left_frames = handle_frames(sparse["left_frame"])
            right_frames = handle_frames(sparse["right_frame"])
            reversed_time = order[0] != 0
        action_frames = action_frames[order]
        # Every written channel in one gather from a (frames, bones, 10) block: C x frames, rows in
        # F-curve order, keys in the action's order.
        flat = self._flat_columns()

        def gather(block):
            values = block.reshape(block.shape[0], -1)[:, flat].T
            return values if identity else values[:, order]
        if sparse is None:
            values = gather(result["channels"])
            if self._linear is not None:
                self._linear.write(values[:prepared])
                replace_keys_many(fcurves[prepared:], action_frames, values[prepared:])
            else:
                replace_keys_many(fcurves, action_frames, values)
            return len(fcurves) * len(action_frames)
        values = gather(sparse["channels"]["value"])
        left_values, right_values = gather(sparse["channels"]["left_value"]), gather(sparse["channels"]["right_value"])
        # A channel that does not change over the range (a bone's side scales in stretch mode) gets a
        # key at each end only, LINEAR: flat, as an animator would key it.
        flat_channel = np.zeros(len(fcurves), bool)
        if len(action_frames) > 2:
            dense = gather(result["channels"])  # every frame
            flat_channel = (dense == dense[:, :1]).all(axis=1)
        early = np.zeros(len(fcurves), bool)  # written by write_constant
        early[list(self._early)] = True
        flat_channel &= ~early
        ends = [0, len(action_frames) - 1]
        flat_fcurves = [fc for fc, f in zip(fcurves, flat_channel) if f]
        if self._bezier is not None:
            for fc in flat_fcurves:
                self._bezier.release(fc)
        replace_keys_many(flat_fcurves, action_frames[ends], values[flat_channel][:, ends])
        varying = ~flat_channel & ~early
        count = (int(varying.sum()), len(action_frames))
        left, right = np.empty(count + (2,)), np.empty(count + (2,))
        left[:, :, 0], left[:, :, 1] = left_frames, left_values[varying]
        right[:, :, 0], right[:, :, 1] = right_frames, right_values[varying]
        if reversed_time:
            left, right = right, left
        write_bezier = replace_keys_bezier_many if self._bezier is None else self._bezier.write
        write_bezier([fc for fc, v in zip(fcurves, varying) if v], action_frames, values[varying], left, right)
        return int(varying.sum()) * len(action_frames) + 2 * int(flat_channel.sum() + early.sum())
