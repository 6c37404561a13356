# SPDX-License-Identifier: GPL-3.0-or-later
"""A motion, as plain data (no bpy): what the file keeps of a line of action on an armature.

A motion is one body line of one armature (its From and To bones), the camera it is seen through,
its frame range, every bake setting, and an ordered stack of layers, bottom first:

- the base: a space-time curve (the last stroke of one Grease Pencil keyframe) or key lines (one
  line per keyframe of a Grease Pencil layer), read from a Grease Pencil object and layer;
- over-sketch layers: one over-sketched key per keyframe of their Grease Pencil layer, each with
  settings of its own (KeySettings);
- wave layers: one wave stroke (the last stroke of one keyframe of their Grease Pencil layer) that
  travels through the line of everything below it, with its settings (WaveSettings);
- twist layers: cans at points of the body line and frames, each with a roll angle (Can): after
  the match each bone rolls about its own axis by the cans' twist at its middle;
- secondary layers: a second body line of the same armature (a wing, the tail, the neck), driven
  by key lines drawn on their own Grease Pencil layer through their own camera, over the motion's
  frames and after it (SecondarySettings): baked with the motion, in one bake.

Baking evaluates the stack; nothing else holds state. store.py keeps a Motion in the .blend (on
the armature object, versioned) and reads it back; gather.py turns it into the core's arrays.
Everything here can be tested on plain Python.
"""

from dataclasses import dataclass, field, replace
import math
import struct

from .errors import BakeError

# The version of the stored data this add-on writes and reads. A file holding a newer version is
# refused (store.py), never half read.
DATA_VERSION = 1

BASE = "base"
OVERSKETCH = "oversketch"
WAVE = "wave"
TWIST = "twist"
SECONDARY = "secondary"
LAYER_KINDS = (BASE, OVERSKETCH, WAVE, TWIST, SECONDARY)
WINS = ("", "main", "secondary")  # who keys the bones a secondary line shares with the main one ("": none shared)
NO_STROKES = (TWIST,)  # the kinds of layer that read no Grease Pencil strokes
# Which way a wave travels through the body line: from its From end (s = 0) to its To end, or back.
TRAVELS = ("head-to-tail", "tail-to-head")

# A relative key keeps the line underneath it at its time (its reference) as view-plane points at
# line parameters s from 0 (the From end) to 1 (the To end): at the body line's joints, where a
# bake asks the line (so that, nothing redrawn, the key is drawn exactly), and at REFERENCE_GRID
# evenly spaced parameters between them (for the line drawn anywhere else).
REFERENCE_GRID = 129

# Each setting's allowed words (the panel's enums, the command line's choices, the core's words).
CHOICES = {
    "lines": ("auto", "curve", "keys"),
    "behavior": ("auto", "path", "bounce", "roll"),
    "timing": ("pen", "index", "arc"),
    "joints": ("length", "even"),
    "bone_stretch": ("stretch", "volume", "rigid"),
    "keys": ("every-frame", "sparse"),
}
KEY_TIMES = ("frame", "curve")
# The frames a motion bakes: "auto" (the drawing's own duration when the base is a curve drawn with
# pen timing, else the scene's range), "drawing", "scene", or "custom" (Motion.frames).
RANGES = ("auto", "drawing", "scene", "custom")


@dataclass
class Settings:
    """Every bake setting of a motion (the panel's and the command line's, by the same names)."""

    lines: str = "auto"          # "curve", "keys", or "auto": keys when the base layer has 2+ keyframes with strokes
    behavior: str = "auto"       # curves: "auto" (by the stroke's features), "path", "bounce", "roll"
    timing: str = "pen"          # curves: "pen" (when usable), "index", or "arc" (arc length: uniform stretch)
    stretch: float = 1.0         # curves: 1 as drawn, 0 rigid, > 1 exaggerated
    max_stretch: float = None    # curves: clamp of the stretch ratio (>= 1), None: no clamp
    joints: str = "length"       # joints along the line: "length" (by rest length) or "even"
    bone_stretch: str = "stretch"  # bones: "stretch" along the bone, "volume" preserving, "rigid" (depth solved)
    inherit_stretch: bool = False  # keep the rig's Inherit Scale (children inherit the stretch); else set None
    keys: str = "every-frame"    # "every-frame": a key on every frame (exact); "sparse": Bezier keys within tolerance
    tolerance: float = 0.002     # sparse keys: the joints' largest drift on screen, over the line's length
    key_span: float = 10.0       # over-sketched keys: frames each side when a key has no neighbour there
    speed: float = 1.0           # a motion as long as its drawing: how many times as fast as drawn
    loop: float = 0.0            # key lines: > 0, they repeat every this many frames (C1 across the seam)
    allow_bones: tuple = ()      # bones the user allows a bake to key although the rig protects them
    # (not stored: a continuing line's bake sets it) > 0: the line continues, behind it, the line of
    # this body ratio following the same curve
    trail_behind: float = 0.0
    # (not stored: a secondary line's bake sets it) its key lines are carried by what it hangs from
    carried: bool = False


@dataclass
class KeySettings:
    """An over-sketched key's own settings. The key itself is a keyframe of its layer's Grease
    Pencil layer (its stroke, and its time: the keyframe's frame)."""

    frame: int                   # its Grease Pencil keyframe, as last seen
    before: float = None         # its interval of influence in frames each side; None: up to the
    after: float = None          # neighbouring key on that side, else the motion's key_span
    time: str = "frame"          # "frame": the keyframe's frame; "curve": when the body passes the curve's nearest point
    relative: bool = False       # add its difference from the line underneath instead of replacing it
    reference: list = None       # relative: the line underneath when it was made: (s, x, y) view-plane points


@dataclass
class WaveSettings:
    """A wave layer's settings. The wave is the last stroke of its layer's keyframe `frame`."""

    cycles: float = 1.0          # the window's turns along the wave over the motion's range...
    frames_per_cycle: float = None  # ...or, when set, one turn every this many frames
    travel: str = "head-to-tail"  # one of TRAVELS
    amplitude: float = 1.0       # its angles' scale (0: none; negative: mirrored)
    start: float = None          # its interval of influence, frames (None: the motion's whole range)...
    end: float = None
    ease: float = 0.0            # ...eased in and out over this many frames at each end


@dataclass
class SecondarySettings:
    """A secondary line: its body line, the camera its key lines are drawn through ("": the motion's),
    its loop (frames; 0 none), and which line keys the bones it shares with the motion's."""

    from_bone: str
    to_bone: str
    camera: str = ""
    loop: float = 0.0
    wins: str = ""
    mirror: bool = False         # also key its mirror line (.L <-> .R bones), mirrored across the armature's X
    continues: bool = False      # it continues the motion's line behind it, on the motion's space-time curve
                                 # later in time (a tail behind the spine): no strokes or camera of its own
    follow_body: bool = False    # its key lines are drawn relative to what it hangs from, and travel with it


@dataclass
class Can:
    """A twist can: at a point of the body line (s: 0 at its From end, 1 at its To end), at a frame,
    rolling the bones there by `angle` (radians)."""

    s: float
    frame: float
    angle: float
    u: float = None              # at a point of the space-time curve (a fraction of its length, 0 to 1): its
                                 # frame is then when the body's middle passes there (found again at each bake)


@dataclass
class Layer:
    """One layer of a motion's stack, and the Grease Pencil strokes it refers to."""

    name: str
    kind: str                    # BASE, OVERSKETCH or WAVE
    stroke: str                  # the Grease Pencil object's name
    gp_layer: str                # its layer's name
    frame: int = None            # the base (a wave): the keyframe whose last stroke is the space-time curve (the wave)
    mute: bool = False
    keys: list = field(default_factory=list)  # over-sketch: KeySettings, in frame order
    stroke_found: bool = True    # False: the object it referred to was deleted (stroke: its last name)
    wave: WaveSettings = None    # a wave layer's settings
    cans: list = field(default_factory=list)  # a twist layer's Cans, in (frame, s) order
    secondary: SecondarySettings = None  # a secondary layer's line


@dataclass
class Motion:
    name: str
    from_bone: str
    to_bone: str
    camera: str = ""             # the camera object's name; "" = the scene's camera
    frames: tuple = None         # range "custom": (start, end), both included
    range: str = "auto"          # one of RANGES
    start: int = 1               # ranges "auto" and "drawing": the first frame
    settings: Settings = field(default_factory=Settings)
    layers: list = field(default_factory=list)
    camera_found: bool = True    # False: the camera it referred to was deleted (camera: its last name)

    @property
    def base(self):
        return self.layers[0]

    def layer(self, name):
        """The layer of that name; BakeError naming the motion's layers when there is none."""
        for layer in self.layers:
            if layer.name == name:
                return layer
        names = ", ".join(repr(layer.name) for layer in self.layers)
        raise BakeError(f"motion {self.name!r} has no layer named {name!r} (its layers: {names})")


def default_name(from_bone, to_bone):
    """A motion's name after its body line: 'spine' for one bone, 'spine.001-spine.004' for two."""
    return from_bone if from_bone == to_bone else f"{from_bone}-{to_bone}"


def unique_name(wanted, taken):
    """wanted, or wanted.001, .002, ... (Blender's way), whichever is not in taken."""
    if wanted not in taken:
        return wanted
    k = 1
    while f"{wanted}.{k:03d}" in taken:
        k += 1
    return f"{wanted}.{k:03d}"


def new_motion(name, from_bone, to_bone, stroke, gp_layer, frame, camera="", frames=None, settings=None,
               range=None, start=1):
    """A motion with only its base: the Grease Pencil layer `gp_layer` of object `stroke`, the
    space-time curve being the last stroke of its keyframe at `frame` (or key lines, as the
    settings' lines say). Its frames: `frames` (a range of its own), else `range` ("auto" by
    default: as long as the drawing, from `start`)."""
    base = Layer(name="Base", kind=BASE, stroke=stroke, gp_layer=gp_layer, frame=frame)
    range = "custom" if frames is not None else (range or "auto")
    return Motion(name=name, from_bone=from_bone, to_bone=to_bone, camera=camera,
                  frames=tuple(frames) if frames is not None else None, range=range, start=int(start),
                  settings=settings or Settings(), layers=[base])


def copied(motion, name, from_bone, to_bone, strokes=None):
    """A copy of a motion for another body line (and armature): its layers and settings, its
    strokes renamed through `strokes` ({old object name: new name}) when they were copied too."""
    strokes = strokes or {}
    layers = [replace(layer, stroke=strokes.get(layer.stroke, layer.stroke),
                      keys=[replace(k, reference=list(k.reference) if k.reference else None) for k in layer.keys])
              for layer in motion.layers]
    return replace(motion, name=name, from_bone=from_bone, to_bone=to_bone, layers=layers,
                   settings=replace(motion.settings, allow_bones=()))


def applied_layers(motion):
    """The layers a bake applies above the base: the unmuted ones, in stack order."""
    return [layer for layer in motion.layers[1:] if not layer.mute]


def check_layers_apart(motion):
    """Each layer reads Grease Pencil strokes of its own: an over-sketch layer on the base's Grease
    Pencil layer would read the base's stroke as a key, and its keys would turn the base into key
    lines. BakeError naming the two."""
    seen = {}
    for layer in motion.layers:
        if layer.kind in NO_STROKES or (layer.secondary is not None and layer.secondary.continues):
            continue  # (a continuing line reads the base's stroke, as the base)
        where = (layer.stroke, layer.gp_layer)
        other = seen.setdefault(where, layer)
        if other is not layer:
            what = "the motion's base" if other.kind == BASE else f"its layer {other.name!r}"
            raise BakeError(f"layer {layer.name!r} of motion {motion.name!r} reads the Grease Pencil layer "
                            f"{layer.gp_layer!r} of {layer.stroke!r}, as {what} does: over-sketch on a Grease Pencil "
                            "layer of its own")


def damaged(motion_name, what):
    return BakeError(f"motion {motion_name!r} is damaged: {what}; it was not read (remove it, or open the file "
                     "in the Space-Time Sketch that wrote it)")


def validate(motion):
    """Checks a motion read back from a file; raises BakeError naming the damage. The file is
    either read whole or refused: never half read."""
    name = motion.name
    if not name:
        raise damaged("", "it has no name")
    if not motion.from_bone or not motion.to_bone:
        raise damaged(name, "its body line has no From or To bone")
    if motion.range not in RANGES:
        raise damaged(name, f"its range is {motion.range!r}, not one of {', '.join(RANGES)}")
    if motion.range == "custom":
        if motion.frames is None:
            raise damaged(name, "its range is its own but has no frames")
        start, end = motion.frames
        if not end > start:
            raise damaged(name, f"its frame range {start}-{end} is empty or reversed")
    s = motion.settings
    for setting, words in CHOICES.items():
        if getattr(s, setting) not in words:
            raise damaged(name, f"its setting {setting} is {getattr(s, setting)!r}, not one of {', '.join(words)}")
    for setting, low in (("stretch", 0.0), ("tolerance", 0.0), ("key_span", 0.0), ("speed", 0.0)):
        value = getattr(s, setting)
        if not (math.isfinite(value) and (value > low if setting != "stretch" else value >= low)):
            raise damaged(name, f"its setting {setting} is {value}")
    if not (math.isfinite(s.loop) and s.loop >= 0.0):
        raise damaged(name, f"its setting loop is {s.loop}")
    if s.max_stretch is not None and not s.max_stretch >= 1.0:
        raise damaged(name, f"its setting max_stretch is {s.max_stretch} (it must be at least 1)")
    if not motion.layers:
        raise damaged(name, "it has no layers (a motion needs its base)")
    layer_names = set()
    for index, layer in enumerate(motion.layers):
        if layer.kind not in LAYER_KINDS:
            raise damaged(name, f"its layer {layer.name!r} is of an unknown kind {layer.kind!r}")
        if index == 0 and layer.kind != BASE:
            raise damaged(name, "its base is not its first layer")
        if index > 0 and layer.kind == BASE:
            raise damaged(name, f"its layer {layer.name!r} is a second base")
        if not layer.name or layer.name in layer_names:
            raise damaged(name, f"two of its layers are named {layer.name!r}" if layer.name else "a layer has no name")
        layer_names.add(layer.name)
        if layer.kind in NO_STROKES:
            _validate_cans(name, layer)
        elif not layer.stroke or not layer.gp_layer:
            raise damaged(name, f"its layer {layer.name!r} refers to no Grease Pencil object or layer")
        elif layer.cans:
            raise damaged(name, f"its layer {layer.name!r} holds twist cans but is a {layer.kind}")
        if layer.kind == BASE and layer.mute:
            raise damaged(name, "its base is muted")
        if layer.kind == SECONDARY:
            sec = layer.secondary
            if sec is None or not sec.from_bone or not sec.to_bone:
                raise damaged(name, f"its secondary layer {layer.name!r} has no body line")
            if sec.wins not in WINS or not (math.isfinite(sec.loop) and sec.loop >= 0.0):
                raise damaged(name, f"its secondary layer {layer.name!r} has wins {sec.wins!r} and loop {sec.loop}")
        elif layer.secondary is not None:
            raise damaged(name, f"its layer {layer.name!r} holds a secondary line but is a {layer.kind}")
        if layer.kind == WAVE:
            _validate_wave(name, layer)
        elif layer.wave is not None:
            raise damaged(name, f"its layer {layer.name!r} holds wave settings but is a {layer.kind}")
        frames_seen = set()
        for key in layer.keys:
            if layer.kind != OVERSKETCH:
                raise damaged(name, f"its layer {layer.name!r} holds over-sketched keys but is a {layer.kind}")
            if key.frame in frames_seen:
                raise damaged(name, f"its layer {layer.name!r} has two keys at frame {key.frame}")
            frames_seen.add(key.frame)
            for side in ("before", "after"):
                value = getattr(key, side)
                if value is not None and not (math.isfinite(value) and value > 0.0):
                    raise damaged(name, f"the key at frame {key.frame} of layer {layer.name!r} has an interval "
                                        f"{side} it of {value} frames")
            if key.time not in KEY_TIMES:
                raise damaged(name, f"the key at frame {key.frame} of layer {layer.name!r} has time {key.time!r}")
            if key.reference is not None and not _reference_ok(key.reference):
                raise damaged(name, f"the key at frame {key.frame} of layer {layer.name!r} has a reference of "
                                    f"{len(key.reference)} points that does not run along the line (its parameters "
                                    "must rise from 0 to 1)")


def _validate_wave(name, layer):
    w = layer.wave
    if w is None:
        raise damaged(name, f"its wave layer {layer.name!r} has no wave settings")
    if w.travel not in TRAVELS:
        raise damaged(name, f"its wave layer {layer.name!r} travels {w.travel!r}, not one of {', '.join(TRAVELS)}")
    if not (math.isfinite(w.cycles) and math.isfinite(w.amplitude)):
        raise damaged(name, f"its wave layer {layer.name!r} has cycles {w.cycles} and amplitude {w.amplitude}")
    if w.frames_per_cycle is not None and not (math.isfinite(w.frames_per_cycle) and w.frames_per_cycle > 0.0):
        raise damaged(name, f"its wave layer {layer.name!r} has {w.frames_per_cycle} frames per cycle")
    if not (math.isfinite(w.ease) and w.ease >= 0.0):
        raise damaged(name, f"its wave layer {layer.name!r} eases over {w.ease} frames")
    if (w.start is None) != (w.end is None) or (w.start is not None and not w.end > w.start):
        raise damaged(name, f"its wave layer {layer.name!r} has an interval {w.start}-{w.end}")


def _validate_cans(name, layer):
    seen = set()
    for can in layer.cans:
        if not (all(math.isfinite(v) for v in (can.s, can.frame, can.angle)) and 0.0 <= can.s <= 1.0):
            raise damaged(name, f"its twist layer {layer.name!r} has a can at {can.s}@{can.frame} of {can.angle}")
        if can.u is not None and not 0.0 <= can.u <= 1.0:
            raise damaged(name, f"its twist layer {layer.name!r} has a can at the curve's point {can.u}")
        if (can.s, can.frame) in seen:
            raise damaged(name, f"its twist layer {layer.name!r} has two cans at {can.s:g}@{can.frame:g}")
        seen.add((can.s, can.frame))


def check_can(can, where):
    """A can as given (command line, panel): BakeError naming the problem."""
    if not all(math.isfinite(v) for v in (can.s, can.frame, can.angle)):
        raise BakeError(f"{where}: a can needs numbers, not {can.s}@{can.frame}:{can.angle}")
    if not 0.0 <= can.s <= 1.0:
        raise BakeError(f"{where}: the can at {can.s:g}@{can.frame:g} lies outside the body line (its place along "
                        "the line runs from 0, the From end, to 1, the To end)")
    if can.u is not None and not (math.isfinite(can.u) and 0.0 <= can.u <= 1.0):
        raise BakeError(f"{where}: a can at a point of the curve takes a fraction of the curve's length from 0 to 1, "
                        f"not {can.u}")


def with_cans(cans, added):
    """Cans with `added` put in (an added can replaces one at the same place and frame), in (frame, s) order."""
    out = {(c.s, c.frame): c for c in cans}
    for c in added:
        out[(c.s, c.frame)] = c
    return sorted(out.values(), key=lambda c: (c.frame, c.s))


def secondary_motion(motion, layer, frames, trail_behind=0.5):
    """The motion a secondary layer bakes: its body line and camera, the motion's frames and
    settings, its key lines (its Grease Pencil layer) as the base, its loop. A line that continues
    the motion's: the motion's base (its space-time curve) and camera, followed behind a line of
    body ratio trail_behind (the motion's, once solved; a stand-in for the checks before)."""
    sec = layer.secondary
    if sec.continues:
        return Motion(name=f"{motion.name} / {layer.name}", from_bone=sec.from_bone, to_bone=sec.to_bone,
                      camera=motion.camera, frames=(int(frames[0]), int(frames[1])), range="custom",
                      settings=replace(motion.settings, lines="curve", behavior="path", loop=0.0,
                                       trail_behind=float(trail_behind)),
                      layers=[replace(motion.layers[0], name="Base")], camera_found=motion.camera_found)
    base = Layer(name="Base", kind=BASE, stroke=layer.stroke, gp_layer=layer.gp_layer, frame=None,
                 stroke_found=layer.stroke_found)
    return Motion(name=f"{motion.name} / {layer.name}", from_bone=sec.from_bone, to_bone=sec.to_bone,
                  camera=sec.camera or motion.camera, frames=(int(frames[0]), int(frames[1])), range="custom",
                  settings=replace(motion.settings, lines="keys", loop=sec.loop, carried=sec.follow_body),
                  layers=[base],
                  camera_found=True)


def check_wave(wave, where):
    """A wave's settings as given (command line, panel): BakeError naming the bad one."""
    if wave.travel not in TRAVELS:
        raise BakeError(f"{where}: a wave travels {' or '.join(TRAVELS)}, not {wave.travel!r}")
    if not math.isfinite(wave.cycles) or wave.cycles == 0.0:
        raise BakeError(f"{where}: a wave needs a number of cycles other than 0, not {wave.cycles}")
    if wave.frames_per_cycle is not None and not (math.isfinite(wave.frames_per_cycle) and wave.frames_per_cycle > 0):
        raise BakeError(f"{where}: a wave's frames per cycle must be positive, not {wave.frames_per_cycle}")
    if not math.isfinite(wave.amplitude):
        raise BakeError(f"{where}: a wave's amplitude must be a number, not {wave.amplitude}")
    if wave.start is not None and not wave.end > wave.start:
        raise BakeError(f"{where}: a wave's interval {wave.start:g}:{wave.end:g} must end after it starts")
    if not (math.isfinite(wave.ease) and wave.ease >= 0.0):
        raise BakeError(f"{where}: a wave's ease must be 0 frames or more, not {wave.ease}")
    if wave.start is not None and 2.0 * wave.ease > wave.end - wave.start:
        raise BakeError(f"{where}: a wave eased over {wave.ease:g} frames at each end needs an interval of at least "
                        f"{2.0 * wave.ease:g} frames, not {wave.start:g}:{wave.end:g}")


def wave_influence(wave, frames):
    """A wave's interval of influence in the core's time units over the motion's frames (start,
    peak, hold, end), or None for its whole range (weight 1 everywhere)."""
    if wave.start is None:
        return None
    span = float(frames[1] - frames[0])
    a, b = (wave.start - frames[0]) / span, (wave.end - frames[0]) / span
    e = min(wave.ease, 0.5 * (wave.end - wave.start)) / span
    return (a, a + e, (b - e) - (a + e), b)


def wave_cycles(wave, frames):
    """The window's turns along the wave over the motion's frames."""
    if wave.frames_per_cycle is not None:
        return float(frames[1] - frames[0]) / wave.frames_per_cycle
    return wave.cycles


def _reference_ok(reference):
    """A reference of 2+ finite (s, x, y) points whose s rise strictly from 0 to 1."""
    if len(reference) < 2 or any(len(p) != 3 or not all(math.isfinite(v) for v in p) for p in reference):
        return False
    s = [p[0] for p in reference]
    return s[0] == 0.0 and s[-1] == 1.0 and all(a < b for a, b in zip(s, s[1:]))


def interval_offsets(frame, interval):
    """(before, after) in frames from an interval (a, b) of frames that must hold `frame` strictly."""
    a, b = interval
    if not a < frame < b:
        raise BakeError(f"the interval {a:g}:{b:g} does not hold its key at frame {frame}: it must start before "
                        "the key's frame and end after it")
    return float(frame - a), float(b - frame)


def keys_of_layer(layer, keyframes):
    """The over-sketched keys of a layer now: one per Grease Pencil keyframe that holds a stroke
    (keyframes: their frames), each with its settings. A key keeps its settings when its keyframe
    is where it was; keyframes that moved (slid in the Dope Sheet) keep theirs in frame order; a
    new keyframe gets the defaults. Returns (keys in frame order, frames whose settings were
    dropped because their keyframe is gone)."""
    frames = sorted(set(int(f) for f in keyframes))
    by_frame = {k.frame: k for k in layer.keys}
    matched = {f: by_frame[f] for f in frames if f in by_frame}
    left_records = [k for k in sorted(layer.keys, key=lambda k: k.frame) if k.frame not in matched]
    left_frames = [f for f in frames if f not in matched]
    # Keyframes slid in the Dope Sheet: the records left over take the keyframes left over in
    # order, each the nearest in order (as many as there are of the fewer).
    if left_records and left_frames:
        if len(left_frames) >= len(left_records):
            # Pick, in order, the keyframes nearest to the records (a slide keeps the order).
            picked = _nearest_in_order([k.frame for k in left_records], left_frames)
            for record, f in zip(left_records, picked):
                matched[f] = replace(record, frame=f)
            left_records = []
        else:
            picked = _nearest_in_order(left_frames, [k.frame for k in left_records])
            kept = {p for p in picked}
            for f, p in zip(left_frames, picked):
                record = next(k for k in left_records if k.frame == p)
                matched[f] = replace(record, frame=f)
            left_records = [k for k in left_records if k.frame not in kept]
    dropped = [k.frame for k in left_records]
    keys = [matched.get(f) or KeySettings(frame=f) for f in frames]
    return keys, dropped


def _nearest_in_order(fewer, more):
    """For each value of `fewer` (sorted), a value of `more` (sorted, len >= len(fewer)), increasing,
    with the least total distance (dynamic programming over the order-keeping choices)."""
    n, m = len(fewer), len(more)
    inf = float("inf")
    # cost[i][j]: the best total for fewer[:i] using more[:j]
    cost = [[inf] * (m + 1) for _ in range(n + 1)]
    for j in range(m + 1):
        cost[0][j] = 0.0
    for i in range(1, n + 1):
        for j in range(i, m + 1):
            cost[i][j] = min(cost[i][j - 1], cost[i - 1][j - 1] + abs(fewer[i - 1] - more[j - 1]))
    picked, j = [], m
    for i in range(n, 0, -1):
        while j > i and cost[i][j] == cost[i][j - 1]:
            j -= 1
        picked.append(more[j - 1])
        j -= 1
    return picked[::-1]


def _f32(x):
    """x as the file keeps it (Blender's float properties are 32-bit)."""
    return None if x is None else struct.unpack("f", struct.pack("f", float(x)))[0]


def as_stored(motion):
    """The motion with every number as the file keeps it: a bake of a motion about to be stored reads
    exactly what a later bake of the stored motion will read (so re-baking gives the same keys, bit
    for bit)."""
    s = motion.settings
    settings = replace(s, stretch=_f32(s.stretch), max_stretch=_f32(s.max_stretch), tolerance=_f32(s.tolerance),
                       key_span=_f32(s.key_span), speed=_f32(s.speed), loop=_f32(s.loop),
                       allow_bones=tuple(s.allow_bones))
    def wave_stored(w):
        return None if w is None else replace(w, cycles=_f32(w.cycles), frames_per_cycle=_f32(w.frames_per_cycle),
                                              amplitude=_f32(w.amplitude), start=_f32(w.start), end=_f32(w.end),
                                              ease=_f32(w.ease))
    layers = [replace(layer, wave=wave_stored(layer.wave),
                      cans=[Can(_f32(c.s), _f32(c.frame), _f32(c.angle), _f32(c.u)) for c in layer.cans], keys=[replace(k, before=_f32(k.before), after=_f32(k.after),
                                           reference=None if k.reference is None
                                           else [(_f32(s), _f32(x), _f32(y)) for s, x, y in k.reference])
                                   for k in layer.keys])
              for layer in motion.layers]
    frames = None if motion.frames is None else (int(motion.frames[0]), int(motion.frames[1]))
    return replace(motion, settings=settings, layers=layers, frames=frames, start=int(motion.start))
