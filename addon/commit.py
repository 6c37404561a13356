# SPDX-License-Identifier: GPL-3.0-or-later
"""A bake's second and last steps (after gather.py's): solve(gathered) starts the core's solve on
its background thread; commit, the core's result written into the file (keys and bone settings).

commit(gathered, pending) waits for the core (pending: the native bake running in the background
while the action and F-curves are made here, ChainKeys), writes the solved values, sets the bone
settings the bake needs, and returns a BakeSummary. Should the core refuse the input or its solve
fail, everything made is taken back (compat.discard) before BakeError is raised: nothing is left
half-written. Storing the motion itself is the caller's (operations.py).
"""

from contextlib import contextmanager
from dataclasses import dataclass, field
import re

import bpy
import numpy as np

from . import compat
from .errors import BakeError
from .gather import _enum_identifiers, connected as _connected
from .keys import BezierKeys, LinearKeys, replace_keys_bezier_many, replace_keys_many
from .rotations import EULER_ORDERS, fit_channels, rotation_channels


@dataclass
class BakeSummary:
    motion: str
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
    bone_stretch: str = "stretch"
    out_of_reach: int = 0       # rigid mode: bone-frames whose part of the line was beyond reach
    common: str = ""            # the common ancestor the solve went outward from
    sketched_keys: list = None  # over-sketched keys: [{"layer", "frame", "interval", "replaces_key_line", "reversed"}]
    loop_frames: list = None    # the stroke's loops: [(frame entering, frame leaving)] where the line's centre is there
    notes: list = field(default_factory=list)  # what the bake changed in the motion, in words
    timing_notice: str = ""     # the core's sentence when it timed the stroke otherwise than asked (bursts), for the panel
    frames_from: str = ""       # why these frames: "the scene's range", "the drawing's 2 s at 24 fps", ...
    warnings: list = field(default_factory=list)  # what is wrong with the strokes as the camera sees them
    scene_range: tuple = None   # ((start, end) before, after) when the bake set the scene's playback range
    # The core's solution, for checks and tools (not in the report): per frame of the range.
    key_frames: int = 0         # sparse keys: how many key frames (each bone channel has one key on each)
    key_error: float = 0.0      # sparse keys: the largest drift of a joint on screen over the line's length
    joint_bones: list = None    # [(bone name, "head" | "tail")] per joint of the line, in line order
    joints_as: object = None    # numpy (F, J, 3): solved joints, armature space
    targets_vp: object = None   # numpy (F, J, 2): the line's targets in the camera's view plane
    line_vp: object = None      # curves: numpy (M, 2): the line followed, in the first frame's view plane
    line_corners: list = None   # curves: the stroke samples that line keeps as corners
    # Plain chains keyed at every frame, no constraint on them: (the core's rig, the channels
    # written), from which poses_as() gives each line bone's pose as Blender evaluates the keys.
    solved: tuple = None

    def poses_as(self):
        """{bone: (F, 4, 4) its pose, armature space, at each frame} of a plain chain keyed at every
        frame (what Blender's evaluation of the keys gives, without stepping the scene), or {}."""
        if self.solved is None:
            return {}
        import spacetime_sketch_native as native
        rig, channels = self.solved
        poses = native.poses_as(rig, channels)
        return {name: poses[:, k] for k, name in enumerate(self.chain)}

    def report(self):
        """A dict for --report: what was baked, and what was found where."""
        return {"motion": self.motion, "armature": self.armature, "chain": self.chain, "stroke": self.stroke,
                "stroke_where": self.stroke_where, "points": self.points, "frames": list(self.frames),
                "keys_written": self.keys, "timing": self.timing, "body_ratio": self.body_ratio,
                "fallbacks": self.fallbacks, "changed_settings": self.changed_settings,
                "parts": self.parts or [], "contacts": self.contacts or [],
                "cusps_found": self.cusps, "loops_found": self.loops, "bone_stretch": self.bone_stretch,
                "common_ancestor": self.common, "out_of_reach": self.out_of_reach,
                "key_frames": self.key_frames or (self.frames[1] - self.frames[0] + 1),
                "frames_from": self.frames_from, "key_error": self.key_error, "sketched_keys": self.sketched_keys or [], "notes": self.notes,
                "warnings": self.warnings}

    # The words the interface uses for the settings a bake changes.
    _SETTING_WORDS = {"inherit_scale=NONE": "Inherit Scale: None", "rotation_mode=QUATERNION": "Quaternion rotation"}

    def short_line(self):
        """What the status bar shows (the full line() goes to the Info editor and the command line):
        what was baked, how many keys, what it changed, in the interface's words."""
        bones = len(self.chain)
        text = (f"Baked {self.motion!r}: {bones} bone{'s' if bones != 1 else ''}, frames {self.frames[0]}-"
                f"{self.frames[1]}, {self.keys:,} keys")
        for setting, names in self.changed_settings.items():
            text += f"; set {self._SETTING_WORDS.get(setting, setting)} on {len(names)} bone{'s' if len(names) != 1 else ''}"
        return text + self._scene_range_words()

    def _scene_range_words(self):
        if self.scene_range is None:
            return ""
        (a, b), (c, d) = self.scene_range
        return f"; the scene's playback range set to the motion's, {c}-{d} (was {a}-{b})"

    def status_line(self, what=""):
        """The status bar's line (a warning when the strokes have one): `what` was done (or short_line()
        without it), then the first warning in a few words; the full warnings are in line()."""
        if not self.warnings:
            return (f"{what}; " if what else "") + self.short_line()
        shorts = list(dict.fromkeys(getattr(w, "short", w) for w in self.warnings))
        more = f"+{len(shorts) - 1} more, " if len(shorts) > 1 else ""
        head = what or f"Baked {self.motion!r}: {self.keys:,} keys"
        return f"{head}. Warning: {shorts[0]} ({more}see Info)"

    def line(self):
        text = (f"baked motion {self.motion!r}: {len(self.chain)} bone{'s' if len(self.chain) != 1 else ''} "
                f"({self.chain[0]}..{self.chain[-1]}) of {self.armature!r} along {self.stroke!r} "
                f"({self.points} points, {self.timing}) over frames {self.frames[0]}-{self.frames[1]}"
                f"{f' ({self.frames_from})' if self.frames_from else ''}: "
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
        if self.sketched_keys:
            count = len(self.sketched_keys)
            text += f"; {count} over-sketched key{'s' if count != 1 else ''} at frame{'s' if count != 1 else ''} "
            text += ", ".join(f"{k['frame']:g}" for k in self.sketched_keys)
        for note in self.notes:
            text += f"; {note}"
        for warning in self.warnings:
            text += f"; warning: {warning}"
        for setting, bones in self.changed_settings.items():
            names = bones[0] if len(bones) == 1 else f"{bones[0]}..{bones[-1]}"
            text += f"; set {setting} on {len(bones)} bone{'s' if len(bones) != 1 else ''} ({names})"
        return text + self._scene_range_words()


def _core_message(message, g):
    """The core's message in the motion's words: its keys named by frame, layer and motion, the camera
    named where it is the camera's doing."""
    def layer(index):
        return f"layer {g.layer_names[int(index) - 1]!r} of motion {g.motion.name!r}"

    def frame(layer_index, key_index):
        return g.key_frames[int(layer_index) - 1][int(key_index) - 1]

    message = re.sub(r"two keys of layer (\d+) \((\d+) and (\d+)\)",
                     lambda m: f"the keys at frames {frame(m[1], m[2])} and {frame(m[1], m[3])} of {layer(m[1])}",
                     message)
    message = re.sub(r"key (\d+) of layer (\d+)", lambda m: f"the key at frame {frame(m[2], m[1])} of {layer(m[2])}",
                     message)
    if "camera's plane" in message:
        return (f"{message} (camera {g.cam.name!r}): move the camera so that the stroke and the armature are "
                "in front of it")
    return message


@contextmanager
def _core_errors(g):
    """The core's ValueError raised as a BakeError in the motion's words."""
    try:
        yield
    except ValueError as exc:
        raise BakeError(_core_message(str(exc), g)) from None


def solve(gathered, check_first=False):
    """The core's bake of a gathered motion, started on its background thread (a PendingBake).
    check_first: check the input here first (ValueError now rather than from the result)."""
    import spacetime_sketch_native as native

    g = gathered
    with _core_errors(g):
        return native.bake(g.rig, g.base, g.layers, default_span=g.default_span, key_tolerance=g.key_tolerance,
                           background=True, check_first=check_first)


class SolveInSteps:
    """solve() with its frames solved a few at a time by the caller (a bake that shows its progress
    and may be stopped between steps: nothing is written meanwhile). The input is checked when it
    is made (BakeError); solve_next(count) solves the next frames; finish() gives what solve()
    gives, for commit: the same keys to the bit, however the frames were stepped."""

    def __init__(self, gathered):
        import spacetime_sketch_native as native

        g = self._g = gathered
        with _core_errors(g):
            self._bake = native.bake_in_steps(g.rig, g.base, g.layers, default_span=g.default_span,
                                              key_tolerance=g.key_tolerance)
        self.frames = self._bake.frames

    @property
    def solved(self):
        return self._bake.solved

    def solve_next(self, count):
        """Solves the next `count` frames (those left at the most); returns how many are solved."""
        with _core_errors(self._g):
            return self._bake.solve_next(count)

    def finish(self):
        """The frames left and the sparse key fit, on the core's background thread (a PendingBake)."""
        return self._bake.finish()


def check(gathered):
    """The core's checks of a gathered motion's input, without solving it (a pass that only checks
    what a later bake will write): BakeError as solve() raises it."""
    import spacetime_sketch_native as native

    g = gathered
    with _core_errors(g):
        native.line_at(g.rig, g.base, g.layers, t=0.0, default_span=g.default_span)


def commit(gathered, pending):
    """Writes a gathered motion's solved keys (pending: solve()'s) and settings; returns a
    BakeSummary. Raises BakeError, leaving the file as it was, when the core refuses the input."""
    g = gathered
    if g.spine is not None:  # solved on the visible chain, keyed on its controls
        chain = [g.arm.data.bones[n] for n in g.spine.controls]
        keys_out = ChainKeys(g.arm, g.gp.name, chain, 0, g.frames, sparse=g.key_tolerance is not None,
                             connected=[False] * len(chain), keep_settings=True, channels=g.spine.channels)
    else:
        chain = g.chain
        # The core checks the rest of the input and solves the frames meanwhile: the F-curves and keys
        # are made now, and taken back should it refuse the input or its solve fail.
        keys_out = ChainKeys(g.arm, g.gp.name, chain, g.common, g.frames, sparse=g.key_tolerance is not None,
                             connected=g.connected, keep_settings=g.controls is not None)
    try:
        converter = g.spine if g.spine is not None else g.curl
        kept_modes = any(keys_out.kept_modes)  # controls rotating in Euler or axis-angle: their own channels
        if g.key_tolerance is not None and converter is None and not kept_modes:
            # while the key fit runs: the flat channels' keys, and the others' made
            keys_out.write_constant(*pending.constant_channels())
            keys_out.make_sparse()
        result = pending.result()
        if converter is not None:  # the core's line turned into the controls' own channels
            converted = converter.convert(result)
            if g.key_tolerance is not None:  # the controls' own keys, the core's key frames among them
                converted["sparse"] = converter.sparse(converted, g.key_tolerance, result["sparse"]["frames"])
            result = converted
        if kept_modes:
            result = in_rotation_modes(result, keys_out.kept_modes, sum(b.length for b in chain), g.key_tolerance)
    except BakeError:
        keys_out.discard()
        raise
    except ValueError as exc:
        keys_out.discard()
        raise BakeError(_core_message(str(exc), g)) from None
    except BaseException:
        keys_out.discard()
        raise
    changed = {}
    for k, bone in enumerate(chain):
        if g.controls is None and g.spine is None and bone.inherit_scale != g.inherit_scale[k]:
            bone.inherit_scale = g.inherit_scale[k]
            changed.setdefault(f"inherit_scale={g.inherit_scale[k]}", []).append(bone.name)
    key_count = keys_out.write(result, changed)
    return summarize(g, result, chain, key_count, changed)


def _timing_notes(result):
    """The core's notice when it timed the stroke otherwise than asked (pen timing in bursts holding
    most of the drawing's time: by arc length), as a note of the summary's line; [] otherwise."""
    notice = result.get("timing_notice") or ""
    return [notice[:1].lower() + notice[1:]] if notice else []


def summarize(g, result, chain, key_count=0, changed=None):
    """The BakeSummary of a gathered motion's solve (result: the core's, or its controls' conversion),
    `key_count` keys written over `chain`, the bone settings `changed`."""
    timing = "keyframed lines" if g.use_keys else f"{result['timing_source']} timing"
    frames = g.frames

    def frame_at(t):  # the DLOA's time t in [0, 1] as a frame of the range (rounded to 0.1)
        return round(frames[0] + t * (frames[1] - frames[0]), 1)

    parts = [{"behavior": p["behavior"], "frames": (frame_at(p["t_begin"]), frame_at(p["t_end"])),
              "u": (p["u_begin"], p["u_end"])} for p in result.get("parts", [])]
    contacts = [{"frame": frame_at(c["t"]), "u": c["u"],
                 "duration_frames": round(c["duration"] * (frames[1] - frames[0]), 2),
                 "point_view_plane": list(c["point_vp"])} for c in result.get("contacts", [])]
    loop_frames = [(_frame_of_u(parts, l["u_enter"]), _frame_of_u(parts, l["u_exit"])) for l in result.get("loops", [])]
    sketched = []
    for name, keys in zip(g.layer_names, result["layer_keys"]):
        for k in keys:
            sketched.append({"layer": name, "frame": frame_at(k["t"]), "interval": (frame_at(k["start"]),
                                                                                    frame_at(k["end"])),
                             "replaces_key_line": k["replaces_key_line"], "reversed": k["reversed"]})
    return BakeSummary(motion=g.motion.name, armature=g.arm.name, chain=[b.name for b in chain], stroke=g.gp.name,
                       stroke_where=g.where, points=g.points, frames=frames, keys=key_count, timing=timing,
                       body_ratio=result["body_ratio"],
                       fallbacks=result["fallbacks"], changed_settings=changed or {}, parts=parts, contacts=contacts,
                       cusps=len(result.get("cusps", [])), loops=len(result.get("loops", [])),
                       bone_stretch=g.motion.settings.bone_stretch, out_of_reach=result["out_of_reach"],
                       common=g.spine.anchor if g.spine is not None else g.names[g.common], sketched_keys=sketched,
                       loop_frames=[f for f in loop_frames if None not in f],
                       notes=list(g.notes) + _timing_notes(result), timing_notice=result.get("timing_notice") or "",
                       frames_from=g.range_why, warnings=list(g.warnings),
                       joint_bones=[(g.names[b], end) for b, end in result["joint_bones"]],
                       joints_as=result["joints_as"], targets_vp=result["targets_vp"],
                       line_vp=result.get("line_vp"), line_corners=result.get("line_corners"),
                       solved=(g.rig, np.asarray(result["channels"])) if _plain_every_frame(g) else None,
                       key_frames=len(result["sparse"]["frames"]) if "sparse" in result else 0,
                       key_error=result["sparse"]["max_error"] if "sparse" in result else 0.0)


def preview(gathered):
    """What a bake of a gathered motion would give (its BakeSummary, no key counted), solved without
    writing anything: for the overlay of a motion not baked in this session (a file opened). The
    core's own line and joints (a controls' conversion changes the channels keyed, not the line)."""
    g = gathered
    with _core_errors(g):
        result = solve(g).result()
    return summarize(g, result, g.chain)


def _frame_of_u(parts, u):
    """The frame (rounded to 0.1) where the line's centre is at arc length u of the stroke (0 to 1),
    interpolated in the part whose u range holds it; None when no part does (key lines)."""
    for p in parts:
        (u0, u1), (f0, f1) = p["u"], p["frames"]
        if min(u0, u1) - 1e-9 <= u <= max(u0, u1) + 1e-9:
            return round(f0 + (f1 - f0) * ((u - u0) / (u1 - u0) if u1 != u0 else 0.0), 1)
    return None


def _plain_every_frame(g):
    """Whether Blender's evaluation of a bake's keys is the core's forward kinematics of its channels:
    a plain chain (no controls, spine or curl mapping) keyed at every frame, no constraint on it."""
    return (g.controls is None and g.spine is None and g.curl is None and g.key_tolerance is None
            and not any(len(g.arm.pose.bones[b.name].constraints) for b in g.chain))


def _pose_arrays(arm, names):
    """The line's pose bones' base data paths (pose.bones["name"], escaped), their location
    values (n x 3) and rotation modes (n identifiers), read in bulk from every pose bone."""
    pose_bones = arm.pose.bones
    row_of = {name: k for k, name in enumerate(pose_bones.keys())}
    rows = [row_of[name] for name in names]
    location = np.empty(3 * len(row_of), np.float32)
    pose_bones.foreach_get("location", location)
    modes = np.empty(len(row_of), np.int32)  # (AXIS_ANGLE is -1)
    pose_bones.foreach_get("rotation_mode", modes)
    identifiers = _enum_identifiers(bpy.types.PoseBone, "rotation_mode")
    paths = [f'pose.bones["{bpy.utils.escape_identifier(name)}"]' for name in names]
    return paths, location.reshape(-1, 3)[rows], [identifiers[int(modes[r])] for r in rows]


_ROTATION_PROPS = {"AXIS_ANGLE": ("rotation_axis_angle", "rotation", 4)}
_ROTATION_PROPS.update({order: ("rotation_euler", "rotation", 3) for order in EULER_ORDERS})


def in_rotation_modes(result, modes, size, tolerance=None):
    """The result's channels with each bone's quaternions turned into its kept rotation mode's
    channels (modes: per bone, an Euler order, AXIS_ANGLE, or None for quaternions), and its sparse
    keys fitted anew on those channels (within `tolerance` of the line's length `size`, the core's
    key frames kept) when it has them: a copy."""
    channels = np.array(result["channels"], dtype=np.float64)
    for i, mode in enumerate(modes):
        if mode is not None:
            channels[:, i, :4] = rotation_channels(channels[:, i, :4], mode)
    out = dict(result)
    out["channels"] = channels
    out["rotation"], out["scale"], out["location"] = channels[..., :4], channels[..., 4:7], channels[..., 7:]
    if result.get("sparse") is not None:
        out["sparse"] = fit_channels(channels, tolerance, result["sparse"]["frames"], size)
    return out


def _moves(chain, common, index, has_location, connected=None):
    """Whether bone `index` of the line needs location keys: never when connected; the common
    ancestor when it is free to move; any other free bone where a location of its own
    (has_location: keys, or a value) would pull its head off the line. None: it depends on the
    solve (the bone needs them where its solved location leaves its rest place; _moves_in)."""
    bone = chain[index]
    if (_connected(bone) if connected is None else connected[index]):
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

    def __init__(self, arm, stroke_name, chain, common, frames, sparse, connected=None, keep_settings=False,
                 channels=None):
        self.made = []
        self._connected, self._keep_settings = connected, keep_settings
        self._only = channels  # per bone, the channels keyed ("rotation", "scale", "location"); None: all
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
        # Kept rotation modes (a rig's controls): the keys go into the bone's own rotation channels.
        self.kept_modes = [mode if self._keep_settings and mode != 'QUATERNION' else None
                           for mode in self._rotation_modes]
        for i, base in enumerate(self._paths):
            location_path = base + ".location"
            has_location = bool(location[i].any()) or any(self._channels.get(location_path, k) for k in range(3))
            props = [_ROTATION_PROPS.get(self.kept_modes[i], ("rotation_quaternion", "rotation", 4)),
                     ("scale", "scale", 3)]
            moves = _moves(chain, common, i, has_location, self._connected)
            if self._only is not None:
                props = [p for p in props if p[1] in self._only[i]]
                if "location" not in self._only[i]:
                    moves = False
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
            if mode != 'QUATERNION' and not self._keep_settings:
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
