# SPDX-License-Identifier: GPL-3.0-or-later
"""Where the file keeps motions: on the armature object (Object.spacetime_sketch), as Blender
properties, so they are saved with the file, undone with Ctrl+Z, and listed in the panel.

The stored data carries a version (motion.DATA_VERSION). read() gives plain motion.Motion
objects, checked whole (motion.validate) before anything uses them: data of a newer version, or
damaged data, is refused with one line, never half read. write() stores a Motion back. Nothing
else here: the panel draws these properties, and operations.py does the work.

Enum items carry fixed numbers (the values stored in the file): new items are appended, never
renumbered.
"""

import bpy

from . import motion as M
from .errors import BakeError


def _is_gp(_self, obj):
    return obj.type == 'GREASEPENCIL'


def _camera_set(self, _context):
    """The field set or cleared by the user: the name kept follows (it tells a deleted camera, whose
    pointer Blender clears without an update, from a field the user emptied)."""
    self.camera_name = self.camera.name if self.camera is not None else ""


def _is_camera(_self, obj):
    return obj.type == 'CAMERA'


def _items(words, labels):
    """Enum items with their stored numbers: (identifier, label, description, number)."""
    return [(w, labels[w][0], labels[w][1], k) for k, w in enumerate(words)]


LABELS = {
    "lines": {"auto": ("Automatic", "Key lines when the base layer has strokes on two or more keyframes, else "
                                    "one space-time curve"),
              "curve": ("Space-Time Curve", "The last stroke of the base keyframe is a path drawn in time"),
              "keys": ("Key Lines", "One line of action per keyframe of the base layer, interpolated")},
    "behavior": {"auto": ("Automatic", "From the stroke's geometry, part by part: cusps bounce, loops roll, the "
                                       "rest follows the path"),
                 "path": ("Path Following", "The body follows the stroke"),
                 "bounce": ("Bounce", "Every cusp of the stroke is a contact"),
                 "roll": ("Roll", "Every loop of the stroke is a roll")},
    "timing": {"pen": ("Pen", "The pen's recorded timing when usable, else the sample index"),
               "index": ("Sample Index", "One step per sample, as the paper"),
               "arc": ("Arc Length", "Uniform speed along the stroke: the body keeps its length")},
    "joints": {"length": ("By Length", "Joints along the line by the bones' rest lengths"),
               "even": ("Evenly", "Joints evenly along the line, whatever the bones' lengths")},
    "bone_stretch": {"stretch": ("Stretch", "Bones stretch along their axis to follow the line's length (the paper)"),
                     "volume": ("Keep Volume", "As Stretch, the other two axes scaled by 1/sqrt(stretch)"),
                     "rigid": ("Rigid", "Bone lengths kept; they turn in depth to reach the line (loose where out "
                                        "of reach)")},
    "keys": {"every-frame": ("Every Frame", "A key on every frame: exact"),
             "sparse": ("Sparse Bezier", "Bezier keys editable in the Graph Editor: one at least every 16 frames, "
                                         "more where needed to keep every joint within the tolerance on screen")},
    "kind": {M.BASE: ("Base", "The motion's base: a space-time curve or key lines"),
             M.OVERSKETCH: ("Over-sketch", "Keys drawn over the body, one per keyframe of its Grease Pencil layer"),
             M.WAVE: ("Wave", "A wave stroke that travels through the line underneath (the last stroke of one "
                              "keyframe of its Grease Pencil layer)"),
             M.TWIST: ("Twist", "Cans on the body line, each rolling the bones there about their own axes at a frame"),
             M.SECONDARY: ("Secondary", "A second body line of the armature, driven by key lines drawn through a "
                                        "camera of its own, baked with the motion")},
    "travel": {"head-to-tail": ("Head to Tail", "The wave travels from the body line's From end to its To end"),
               "tail-to-head": ("Tail to Head", "The wave travels from the body line's To end to its From end")},
    "range": {"auto": ("Automatic", "As long as the drawing when the base stroke has pen timing, else the scene's "
                                    "range"),
              "drawing": ("As Drawn", "The drawing's own duration at the motion's speed, from its start frame"),
              "scene": ("Scene", "The scene's frame range"),
              "custom": ("Custom", "Frames of the motion's own")},
    "time": {"frame": ("Frame", "The key's time is its keyframe's frame"),
             "curve": ("Nearest on Curve", "The key's time is when the body passes the curve's point nearest to it")},
}


class SPACETIME_SKETCH_Point(bpy.types.PropertyGroup):
    s: bpy.props.FloatProperty()  # its parameter along the line
    x: bpy.props.FloatProperty()
    y: bpy.props.FloatProperty()


class SPACETIME_SKETCH_Key(bpy.types.PropertyGroup):
    """An over-sketched key's settings (the key is its Grease Pencil keyframe)."""

    frame: bpy.props.IntProperty(name="Frame", description="The key's Grease Pencil keyframe (as last baked)")
    use_interval: bpy.props.BoolProperty(
        name="Own Interval", default=False,
        description="Blend over frames of its own each side; off: up to the neighbouring keys (or the motion's "
                    "Key Span when there is none)")
    before: bpy.props.FloatProperty(name="Before", default=10.0, min=0.01, soft_max=100.0,
                                    description="Frames before the key over which it blends in")
    after: bpy.props.FloatProperty(name="After", default=10.0, min=0.01, soft_max=100.0,
                                   description="Frames after the key over which it blends out")
    time: bpy.props.EnumProperty(name="Time", items=_items(M.KEY_TIMES, LABELS["time"]), default="frame")
    relative: bpy.props.BoolProperty(
        name="Relative", default=False,
        description="Add the key's difference from the line underneath (it rides on a redrawn base) instead of "
                    "replacing the motion around it")
    reference: bpy.props.CollectionProperty(type=SPACETIME_SKETCH_Point)


class SPACETIME_SKETCH_Can(bpy.types.PropertyGroup):
    """A twist can: a place on the body line, a frame, a roll."""

    s: bpy.props.FloatProperty(name="Along", default=0.5, min=0.0, max=1.0,
                               description="Where on the body line: 0 at its From end, 1 at its To end")
    frame: bpy.props.FloatProperty(name="Frame", default=1.0, description="The frame the can's roll is set for")
    angle: bpy.props.FloatProperty(name="Roll", default=0.0, subtype='ANGLE', soft_min=-6.2832, soft_max=6.2832,
                                   description="How far the bones there roll about their own axes")
    use_curve: bpy.props.BoolProperty(
        name="At a Point of the Curve", default=False,
        description="Time the can by a point of the space-time curve: its frame is when the body's middle passes "
                    "there (found again at each bake, so it follows a redrawn curve)")
    u: bpy.props.FloatProperty(name="Curve Point", default=0.5, min=0.0, max=1.0, subtype='FACTOR',
                               description="The point of the space-time curve, as a fraction of its length")


class SPACETIME_SKETCH_Layer(bpy.types.PropertyGroup):
    # name: the PropertyGroup's own (the list's rename)
    kind: bpy.props.EnumProperty(name="Kind", items=_items(M.LAYER_KINDS, LABELS["kind"]), default=M.OVERSKETCH)
    mute: bpy.props.BoolProperty(name="Mute", default=False, description="A muted layer does not apply")
    stroke: bpy.props.PointerProperty(name="Strokes", type=bpy.types.Object, poll=_is_gp,
                                      description="The Grease Pencil object holding the layer's strokes")
    stroke_name: bpy.props.StringProperty(description="The Grease Pencil object's name when last stored")
    gp_layer: bpy.props.StringProperty(name="Layer", description="The Grease Pencil layer holding the strokes")
    frame: bpy.props.IntProperty(name="Keyframe", description="The base: the keyframe holding the space-time curve")
    keys: bpy.props.CollectionProperty(type=SPACETIME_SKETCH_Key)
    active_key: bpy.props.IntProperty()
    # A wave layer's settings (motion.WaveSettings); its stroke is the last of keyframe `frame`.
    cycles: bpy.props.FloatProperty(name="Cycles", default=1.0, soft_min=-10.0, soft_max=10.0,
                                    description="A wave: how many times it travels through the body over the motion's "
                                                "range")
    use_frames_per_cycle: bpy.props.BoolProperty(
        name="Frames per Cycle", default=False,
        description="A wave: time its travel by frames per cycle instead of cycles over the range")
    frames_per_cycle: bpy.props.FloatProperty(name="Frames", default=24.0, min=0.01, soft_max=500.0,
                                              description="A wave: the frames it takes to travel through once")
    travel: bpy.props.EnumProperty(name="Travel", items=_items(M.TRAVELS, LABELS["travel"]), default="head-to-tail")
    amplitude: bpy.props.FloatProperty(name="Amplitude", default=1.0, soft_min=-3.0, soft_max=3.0,
                                       description="A wave: the scale of its angles (0: none, negative: mirrored)")
    use_wave_interval: bpy.props.BoolProperty(
        name="Own Interval", default=False, description="A wave: apply over frames of its own (else the whole range)")
    wave_start: bpy.props.FloatProperty(name="Start", default=1.0, description="A wave: the first frame it applies on")
    wave_end: bpy.props.FloatProperty(name="End", default=100.0, description="A wave: the last frame it applies on")
    # A secondary layer's line: its body line, its camera, its loop, who keys shared bones.
    sec_from: bpy.props.StringProperty(name="From", description="A secondary line: the bone at its start")
    sec_to: bpy.props.StringProperty(name="To", description="A secondary line: the bone at its end")
    sec_camera: bpy.props.PointerProperty(name="Camera", type=bpy.types.Object, poll=_is_camera,
                                          description="A secondary line: the camera its key lines are drawn "
                                                      "through (empty: the motion's)")
    sec_loop: bpy.props.FloatProperty(name="Loop", default=0.0, min=0.0, soft_max=500.0,
                                      description="A secondary line: repeat its key lines every this many frames "
                                                  "(0: no loop)")
    sec_mirror: bpy.props.BoolProperty(
        name="Mirror", default=False,
        description="A secondary line: also key its mirror line (the .L/.R bones opposite), mirrored across the "
                    "armature's X axis (the second wing from the first)")
    sec_continues: bpy.props.BoolProperty(
        name="Continues", default=False,
        description="A secondary line: continue the motion's line behind it, on the motion's space-time curve later "
                    "in time (a tail behind the spine); it has no strokes of its own")
    sec_follow_body: bpy.props.BoolProperty(
        name="Follow Body", default=False,
        description="A secondary line: its key lines are drawn relative to what it hangs from and travel with it "
                    "(a flap that loops on a flying body); off: they stay where they were drawn in the view")
    sec_wins: bpy.props.EnumProperty(
        name="Shared Bones", default="none",
        items=[("none", "None Shared", "The secondary line shares no bone with the motion's"),
               ("main", "Main Wins", "Bones both lines drive keep the motion's keys"),
               ("secondary", "Secondary Wins", "Bones both lines drive take the secondary line's keys")])
    cans: bpy.props.CollectionProperty(type=SPACETIME_SKETCH_Can)  # a twist layer's
    active_can: bpy.props.IntProperty()
    wave_drawn: bpy.props.BoolProperty(description="A wave: its stroke was found (on keyframe `frame`)")
    ease: bpy.props.FloatProperty(name="Ease", default=0.0, min=0.0, soft_max=100.0,
                                  description="A wave: frames over which it fades in at its start and out at its end")


def _setting(setting, **kw):
    words = M.CHOICES[setting]
    return bpy.props.EnumProperty(items=_items(words, LABELS[setting]), default=getattr(M.Settings, setting), **kw)


class SPACETIME_SKETCH_Motion(bpy.types.PropertyGroup):
    # name: the PropertyGroup's own
    from_bone: bpy.props.StringProperty(name="From", description="The bone at the body line's start")
    to_bone: bpy.props.StringProperty(
        name="To", description="The bone at the body line's end: below the first, above it, or anywhere in the tree "
                               "(the line then runs through their common ancestor); the same bone for one segment")
    camera: bpy.props.PointerProperty(name="Camera", type=bpy.types.Object, poll=_is_camera,
                                      description="The camera the strokes are seen through (empty: the scene's camera)",
                                      update=_camera_set)
    camera_name: bpy.props.StringProperty()
    range_mode: bpy.props.EnumProperty(name="Range", items=_items(M.RANGES, LABELS["range"]), default="auto")
    start_frame: bpy.props.IntProperty(name="Start", default=1,
                                       description="A motion as long as its drawing starts at this frame")
    speed: bpy.props.FloatProperty(name="Speed", default=1.0, min=0.01, soft_max=10.0,
                                   description="A motion as long as its drawing: how many times as fast as drawn "
                                               "(1: real time at the scene's frame rate)")
    frame_start: bpy.props.IntProperty(name="Start", default=1)
    frame_end: bpy.props.IntProperty(name="End", default=100)
    lines: _setting("lines", name="Lines")
    behavior: _setting("behavior", name="Behavior")
    timing: _setting("timing", name="Timing")
    joints: _setting("joints", name="Joints")
    bone_stretch: _setting("bone_stretch", name="Bones")
    keys: _setting("keys", name="Keys")
    stretch: bpy.props.FloatProperty(name="Stretch", default=1.0, min=0.0, soft_max=3.0,
                                     description="Squash and stretch from drawing speed: 1 as drawn, 0 rigid, above 1 "
                                                 "exaggerated")
    use_max_stretch: bpy.props.BoolProperty(name="Clamp Stretch", default=False, description="Limit each bone's stretch")
    max_stretch: bpy.props.FloatProperty(name="Max Stretch", default=2.0, min=1.0, soft_max=10.0,
                                         description="Stretch ratios are kept within [1/this, this]")
    inherit_stretch: bpy.props.BoolProperty(
        name="Inherit Stretch", default=False,
        description="Children inherit their parent's stretch as the rig's Inherit Scale says; off: the line's child "
                    "bones are set to Inherit Scale None (reported)")
    tolerance: bpy.props.FloatProperty(
        name="Tolerance", default=0.002, min=1e-6, soft_max=0.05, precision=4,
        description="Sparse keys: how far a joint may drift on screen from the exact solution, as a fraction of the "
                    "body line's length")
    loop: bpy.props.FloatProperty(
        name="Loop", default=0.0, min=0.0, soft_max=500.0,
        description="Key lines: repeat them every this many frames, smoothly across the seam (0: no loop)")
    key_span: bpy.props.FloatProperty(
        name="Key Span", default=10.0, min=0.1, soft_max=100.0,
        description="Over-sketched keys: the frames each side a key blends over when it has no neighbouring key there")
    allow_bones: bpy.props.StringProperty(
        name="Allow Bones", description="Bones the rig protects (mechanism, constraints) that a bake may key anyway, "
                                        "separated by commas")
    layers: bpy.props.CollectionProperty(type=SPACETIME_SKETCH_Layer)
    active_layer: bpy.props.IntProperty()
    live: bpy.props.BoolProperty(
        name="Live", default=False,
        description="Bake the motion again as soon as a stroke is finished on one of its Grease Pencil layers (in "
                    "the stroke's own undo step)")
    live_error: bpy.props.StringProperty(name="Live Message",
                                         description="Why the last live re-bake kept the motion's keys")
    live_strokes: bpy.props.StringProperty(
        name="Baked Strokes", options={'HIDDEN'},
        description="The fingerprint of the strokes the motion was last baked from (watch.py: a live motion whose "
                    "strokes no longer match is baked again)")
    baked: bpy.props.StringProperty(
        name="Bake", options={'HIDDEN'},
        description="A token new with each bake of the motion (mark_baked): undo brings back the one its keys go "
                    "with, and the overlay draws the bake that token names")
    baked_frames: bpy.props.IntVectorProperty(
        name="Baked Frames", size=2, options={'HIDDEN'},
        description="The frames of the motion's last bake (first, last), shown in the panel beside the scene's")
    baked_notice: bpy.props.StringProperty(
        name="Bake Notice", options={'HIDDEN'},
        description="What the last bake did otherwise than asked, for the panel (a stroke drawn in bursts timed by "
                    "arc length)")
    fit_scene: bpy.props.BoolProperty(
        name="Fit Scene", options={'HIDDEN'},
        description="Quick Start's motion: the scene's playback range follows its bakes while it is the scene's only "
                    "motion and the range is the one its last bake set (operations.scene_follows)")


class SPACETIME_SKETCH_Store(bpy.types.PropertyGroup):
    version: bpy.props.IntProperty(description="The version of the stored motions' data")
    motions: bpy.props.CollectionProperty(type=SPACETIME_SKETCH_Motion)
    active_motion: bpy.props.IntProperty()


classes = (SPACETIME_SKETCH_Point, SPACETIME_SKETCH_Key, SPACETIME_SKETCH_Can, SPACETIME_SKETCH_Layer, SPACETIME_SKETCH_Motion,
           SPACETIME_SKETCH_Store)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.spacetime_sketch = bpy.props.PointerProperty(type=SPACETIME_SKETCH_Store)


def unregister():
    del bpy.types.Object.spacetime_sketch
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)


# --- Reading ------------------------------------------------------------------------------------

def _check_version(arm):
    store = arm.spacetime_sketch
    if len(store.motions) and store.version > M.DATA_VERSION:
        raise BakeError(f"armature {arm.name!r} holds motions stored by a newer Space-Time Sketch (data version "
                        f"{store.version}; this one reads up to {M.DATA_VERSION}): update the extension to use them; "
                        "nothing was read")
    if len(store.motions) and store.version < 1:
        raise M.damaged(store.motions[0].name, "the stored data has no version")


def _read_key(k):
    reference = None
    if len(k.reference):
        n = len(k.reference)
        import numpy as np
        ss, xs, ys = np.empty(n, np.float32), np.empty(n, np.float32), np.empty(n, np.float32)
        k.reference.foreach_get("s", ss)
        k.reference.foreach_get("x", xs)
        k.reference.foreach_get("y", ys)
        reference = [(float(s), float(x), float(y)) for s, x, y in zip(ss, xs, ys)]
    return M.KeySettings(frame=k.frame, before=k.before if k.use_interval else None,
                         after=k.after if k.use_interval else None, time=k.time, relative=k.relative,
                         reference=reference)


def _read_motion(m):
    s = M.Settings(lines=m.lines, behavior=m.behavior, timing=m.timing, stretch=m.stretch,
                   max_stretch=m.max_stretch if m.use_max_stretch else None, joints=m.joints,
                   bone_stretch=m.bone_stretch, inherit_stretch=m.inherit_stretch, keys=m.keys,
                   tolerance=m.tolerance, key_span=m.key_span, speed=m.speed, loop=m.loop,
                   allow_bones=tuple(b.strip() for b in m.allow_bones.split(",") if b.strip()))
    layers = []
    for lay in m.layers:
        found = lay.stroke is not None
        wave = None
        if lay.kind == M.WAVE:
            wave = M.WaveSettings(cycles=lay.cycles, frames_per_cycle=lay.frames_per_cycle if lay.use_frames_per_cycle
                                  else None, travel=lay.travel, amplitude=lay.amplitude,
                                  start=lay.wave_start if lay.use_wave_interval else None,
                                  end=lay.wave_end if lay.use_wave_interval else None, ease=lay.ease)
        frame = lay.frame if lay.kind != M.WAVE or lay.wave_drawn else None
        secondary = None
        if lay.kind == M.SECONDARY:
            secondary = M.SecondarySettings(from_bone=lay.sec_from, to_bone=lay.sec_to,
                                            camera=lay.sec_camera.name if lay.sec_camera is not None else "",
                                            loop=lay.sec_loop, wins="" if lay.sec_wins == "none" else lay.sec_wins,
                                            mirror=lay.sec_mirror, continues=lay.sec_continues,
                                            follow_body=lay.sec_follow_body)
        layers.append(M.Layer(name=lay.name, kind=lay.kind, stroke=lay.stroke.name if found else lay.stroke_name,
                              gp_layer=lay.gp_layer, frame=frame, mute=lay.mute,
                              keys=[_read_key(k) for k in lay.keys], stroke_found=found, wave=wave,
                              cans=[M.Can(s=c.s, frame=c.frame, angle=c.angle, u=c.u if c.use_curve else None)
                                    for c in lay.cans],
                              secondary=secondary))
    camera_found = m.camera is not None or not m.camera_name
    return M.Motion(name=m.name, from_bone=m.from_bone, to_bone=m.to_bone,
                    camera=m.camera.name if m.camera is not None else (m.camera_name or None),
                    frames=(m.frame_start, m.frame_end) if m.range_mode == "custom" else None, range=m.range_mode,
                    start=m.start_frame, settings=s, layers=layers, camera_found=camera_found)


def read(arm):
    """Every motion of an armature object, checked (BakeError if any is newer or damaged)."""
    _check_version(arm)
    motions = [_read_motion(m) for m in arm.spacetime_sketch.motions]
    names = set()
    for m in motions:
        M.validate(m)
        if m.name in names:
            raise M.damaged(m.name, "two motions of the armature have this name")
        names.add(m.name)
    return motions


def read_motion(arm, name):
    """One motion of an armature (all of them checked first): BakeError when there is none of that name."""
    motions = read(arm)
    for m in motions:
        if m.name == name:
            return m
    listed = ", ".join(repr(m.name) for m in motions) or "none"
    raise BakeError(f"armature {arm.name!r} has no motion named {name!r} (its motions: {listed})")


def names(arm):
    return [m.name for m in arm.spacetime_sketch.motions]


def armatures_with_motions():
    return [obj for obj in bpy.data.objects if obj.type == 'ARMATURE' and len(obj.spacetime_sketch.motions)]


def stored_motions():
    """(armature object, stored motion item) of every motion of every armature of the file."""
    for arm in bpy.data.objects:
        if arm.type == 'ARMATURE':
            for item in arm.spacetime_sketch.motions:
                yield arm, item


# --- Writing ------------------------------------------------------------------------------------

def _write_key(k, key):
    k.frame = key.frame
    k.use_interval = key.before is not None or key.after is not None
    if k.use_interval:
        # Both sides are set together (an own interval); a side left open keeps the stored value.
        if key.before is not None:
            k.before = key.before
        if key.after is not None:
            k.after = key.after
    k.time = key.time
    k.relative = key.relative
    k.reference.clear()
    if key.reference:
        for s, x, y in key.reference:
            p = k.reference.add()
            p.s, p.x, p.y = s, x, y


def _write_layer(lay, layer):
    lay.name = layer.name
    lay.kind = layer.kind
    lay.mute = layer.mute
    obj = bpy.data.objects.get(layer.stroke) if layer.stroke_found else None
    lay.stroke = obj if obj is not None and obj.type == 'GREASEPENCIL' else None
    lay.stroke_name = layer.stroke
    lay.gp_layer = layer.gp_layer
    lay.frame = layer.frame if layer.frame is not None else 0
    lay.keys.clear()
    for key in layer.keys:
        _write_key(lay.keys.add(), key)
    sec = layer.secondary
    if sec is not None:
        lay.sec_from, lay.sec_to, lay.sec_loop = sec.from_bone, sec.to_bone, sec.loop
        cam = bpy.data.objects.get(sec.camera) if sec.camera else None
        lay.sec_camera = cam if cam is not None and cam.type == 'CAMERA' else None
        lay.sec_wins = sec.wins or "none"
        lay.sec_mirror, lay.sec_continues, lay.sec_follow_body = sec.mirror, sec.continues, sec.follow_body
    lay.cans.clear()
    for can in layer.cans:
        c = lay.cans.add()
        c.s, c.frame, c.angle = can.s, can.frame, can.angle
        c.use_curve, c.u = can.u is not None, can.u if can.u is not None else 0.5
    lay.active_can = min(lay.active_can, max(0, len(lay.cans) - 1))
    lay.wave_drawn = layer.frame is not None
    w = layer.wave
    if w is not None:
        lay.cycles, lay.travel, lay.amplitude, lay.ease = w.cycles, w.travel, w.amplitude, w.ease
        lay.use_frames_per_cycle = w.frames_per_cycle is not None
        if w.frames_per_cycle is not None:
            lay.frames_per_cycle = w.frames_per_cycle
        lay.use_wave_interval = w.start is not None
        if w.start is not None:
            lay.wave_start, lay.wave_end = w.start, w.end
    lay.active_key = min(lay.active_key, max(0, len(lay.keys) - 1))


def write(arm, motion, index=None):
    """Stores a motion on the armature: replaces the one of the same name (or the one at index),
    or adds it. Returns its index."""
    store = arm.spacetime_sketch
    store.version = M.DATA_VERSION
    if index is None:
        index = next((k for k, m in enumerate(store.motions) if m.name == motion.name), None)
    if index is None:
        m = store.motions.add()
        index = len(store.motions) - 1
    else:
        m = store.motions[index]
    m.name = motion.name
    m.from_bone, m.to_bone = motion.from_bone, motion.to_bone
    cam = bpy.data.objects.get(motion.camera) if motion.camera and motion.camera_found else None
    m.camera = cam if cam is not None and cam.type == 'CAMERA' else None
    m.camera_name = motion.camera or ""
    m.range_mode = motion.range
    m.start_frame = motion.start
    if motion.frames is not None:
        m.frame_start, m.frame_end = motion.frames
    s = motion.settings
    for setting in M.CHOICES:
        setattr(m, setting, getattr(s, setting))
    m.stretch = s.stretch
    m.use_max_stretch = s.max_stretch is not None
    if s.max_stretch is not None:
        m.max_stretch = s.max_stretch
    m.inherit_stretch = s.inherit_stretch
    m.tolerance = s.tolerance
    m.key_span = s.key_span
    m.loop = s.loop
    m.speed = s.speed
    m.allow_bones = ", ".join(s.allow_bones)
    # Layers: the stored list made to match, item by item (kept items keep their place in the UI).
    while len(m.layers) > len(motion.layers):
        m.layers.remove(len(m.layers) - 1)
    while len(m.layers) < len(motion.layers):
        m.layers.add()
    for lay, layer in zip(m.layers, motion.layers):
        _write_layer(lay, layer)
    m.active_layer = min(m.active_layer, max(0, len(m.layers) - 1))
    return index


def mark_baked(arm, name, frames, notice=""):
    """Gives stored motion `name` of `arm` a new bake token, its frames and its notice (every bake:
    its keys were just written over `frames`, (first, last); `notice`: what the bake did otherwise
    than asked, for the panel). Returns the token."""
    import uuid
    token = uuid.uuid4().hex
    item = arm.spacetime_sketch.motions[name]
    item.baked, item.baked_frames, item.baked_notice = token, frames, notice
    return token


def remove(arm, name):
    store = arm.spacetime_sketch
    index = next((k for k, m in enumerate(store.motions) if m.name == name), None)
    if index is None:
        raise BakeError(f"armature {arm.name!r} has no motion named {name!r}")
    store.motions.remove(index)
    store.active_motion = min(store.active_motion, max(0, len(store.motions) - 1))
