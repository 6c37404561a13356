# SPDX-License-Identifier: GPL-3.0-or-later
"""The line in the viewport (issue 14, point 3): a 3D view overlay drawn with Blender's gpu module.

For each baked motion of a visible armature:
- the line of action at the current frame (the line the body is matched to), over the rig;
- the path of the line's centre of mass with one tick per frame, like Motion Paths (their spacing
  shows the speed), each part coloured by its behaviour (path, bounce, roll); contacts marked, and
  each loop of the stroke where the line's centre enters and leaves it;
- over-sketched keys' intervals of influence along that path, and the key's own frame; waves'
  windows (their intervals of influence) along it.

What is drawn comes from the motion's bakes in this session (remember(), called by every bake:
the panel, Live, the command line), in world space; nothing is stored in the file but the token
each bake leaves on the motion (store.mark_baked). The overlay keeps what each of a motion's last
bakes drew under its token and draws the one whose token the motion holds now: undo and redo bring
back the motion's older or newer token with its keys, so the overlay shows the motion as it is
after them, and nothing for a motion with no bake (a Quick Start's before its first stroke, or
after Ctrl+Z took the first stroke and its keys back), a removed motion or a hidden armature. A
motion whose token it has nothing for (a file just opened) is solved once for it, writing nothing
(fill(): operations.preview, in a timer); one that cannot be solved shows nothing. Motions baked
before tokens existed (token empty in a file opened) are solved the same way. The draw handler
exists only while the
overlay is on (Scene > Space-Time Sketch > Show Line, in the panel and in the viewport's Overlays
popover): off, it costs nothing.

Coordinate spaces: the core's targets are in each frame's camera view plane (x/-z, y/-z in camera
space for a perspective camera; x, y for an orthographic one); they are lifted back into world space
at the depth of the joint the solve put there, so the line sits on the rig and, through the camera,
exactly where the line of action is.
"""

import bpy
import numpy as np

from . import compat

# Colours (linear RGBA): the line of action, and the path per behaviour.
LINE = (1.0, 0.45, 0.0, 1.0)
BEHAVIOUR = {"path": (0.2, 0.6, 1.0, 1.0), "bounce": (0.2, 0.9, 0.3, 1.0), "roll": (0.8, 0.3, 1.0, 1.0)}
KEY = (1.0, 0.9, 0.1, 1.0)
WAVE = (0.1, 0.9, 0.9, 1.0)
CONTACT = (1.0, 0.15, 0.15, 1.0)
LOOP = (1.0, 1.0, 1.0, 1.0)  # (where the line's centre enters and leaves each loop of the stroke)

_cache = {}      # (armature name, motion name) -> {bake token: Shown}, the last HISTORY bakes, oldest first
_tried = set()   # (armature name, motion name, token) fill() could not solve: not tried again until a load
_legacy = set()  # (armature name, motion name) with no token when the file was opened (baked before tokens)
_handle = None   # the SpaceView3D draw handler while the overlay is on
HISTORY = 8      # bakes kept per motion (undo and redo steps back and forth draw without a solve)


class Shown:
    """What the overlay draws of one motion, world space: per frame of `frames` the line of action
    (F x J x 3) and its centre of mass (F x 3); per frame its behaviour; the contacts' frames; the
    over-sketched keys' (frame, first, last)."""

    def __init__(self, frames, line_ws, behaviours, contacts, keys, waves=(), loops=()):
        self.frames, self.line_ws, self.behaviours = tuple(frames), line_ws, behaviours
        seg = np.linalg.norm(np.diff(line_ws, axis=1), axis=2)  # (F, J - 1)
        mid = 0.5 * (line_ws[:, 1:] + line_ws[:, :-1])
        self.centre_ws = (mid * seg[:, :, None]).sum(axis=1) / np.maximum(seg.sum(axis=1), 1e-12)[:, None]
        self.contacts, self.keys, self.waves, self.loops = contacts, keys, list(waves), list(loops)
        self.batches = None  # (made in the draw callback, where there is a GPU context)
        self.line_batches = {}  # frame index -> the line of action's batch there (made when first drawn)

    def index(self, frame):
        """The index in `frames` of a scene frame, or of a mark's frame (contacts and keys are in
        tenths of a frame: the nearest), clamped to the motion's frames."""
        return int(np.clip(round(frame - self.frames[0]), 0, len(self.line_ws) - 1))

    def at(self, frame):
        """The line of action at a scene frame (clamped to the motion's frames)."""
        return self.line_ws[self.index(frame)]


def lift(targets_vp, joints_as, world_from_armature, world_from_camera, orthographic):
    """The core's per-frame targets (F x J x 2, view plane) in world space (F x J x 3), each at the
    camera-space depth of its solved joint (joints_as: F x J x 3, armature space)."""
    targets_vp, joints_as = np.asarray(targets_vp, float), np.asarray(joints_as, float)
    wa, wc = np.asarray(world_from_armature, float), np.asarray(world_from_camera, float)
    # (the camera's matrices are rigid, scale removed: inverted as [R^T, -R^T t]; numpy's batched
    # inverse costs 10 us a frame)
    camera_from_world = np.zeros_like(wc)
    camera_from_world[:, :3, :3] = wc[:, :3, :3].transpose(0, 2, 1)
    camera_from_world[:, :3, 3] = -(camera_from_world[:, :3, :3] @ wc[:, :3, 3:4])[:, :, 0]
    camera_from_world[:, 3, 3] = 1.0
    joints_cs = _transformed(camera_from_world, _transformed(wa, joints_as))
    depth = -joints_cs[:, :, 2:3]
    xy = targets_vp if orthographic else targets_vp * depth
    return _transformed(wc, np.concatenate([xy, -depth], axis=2))


def _transformed(m, points):
    """Per frame f, the points (F x J x 3) through the 4 x 4 matrix m[f] (F x 4 x 4), as one batched
    matrix product (einsum or broadcast products cost ten times as much on these small blocks)."""
    return points @ m[:, :3, :3].transpose(0, 2, 1) + m[:, None, :3, 3]


def remember(gathered, summary, token=None):
    """Keeps what the overlay draws of a motion just baked (gathered: gather.Gathered, summary: its
    commit.BakeSummary), under the bake's token (None: the token the stored motion holds now)."""
    if summary.targets_vp is None or summary.joints_as is None:
        return
    g, rig = gathered, gathered.rig
    frames = summary.frames
    count = frames[1] - frames[0] + 1
    line_ws = lift(summary.targets_vp, summary.joints_as, rig["world_from_armature"], rig["world_from_camera"],
                   rig["orthographic"])
    behaviours = ["path"] * count
    for part in summary.parts or []:
        first, last = part["frames"]
        for k in range(max(0, int(np.floor(first)) - frames[0]), min(count, int(np.ceil(last)) - frames[0] + 1)):
            behaviours[k] = part["behavior"]
    contacts = [float(c["frame"]) for c in summary.contacts or []]
    keys = [(float(k["frame"]), float(k["interval"][0]), float(k["interval"][1])) for k in summary.sketched_keys or []]
    # Each applied wave's window, frames (its interval of influence; else the motion's range).
    waves = [(float(frames[0] if x.wave.start is None else x.wave.start),
              float(frames[1] if x.wave.end is None else x.wave.end))
             for x in g.motion.layers[1:] if x.wave is not None and not x.mute]
    loops = [(float(a), float(b)) for a, b in summary.loop_frames or []]
    key = (g.arm.name, g.motion.name)
    if token is None:
        item = _item(*key)
        token = item.baked if item is not None else ""
    history = _cache.setdefault(key, {})
    history.pop(token, None)
    history[token] = Shown(frames, line_ws, behaviours, contacts, keys, waves, loops)
    while len(history) > HISTORY:
        del history[next(iter(history))]
    _redraw()


def fill():
    """Solves for the overlay, writing nothing, each motion of a visible armature it has nothing of
    (a file just opened), while some scene shows the line. Returns the (armature name, motion name)
    filled."""
    from . import operations, store
    from .errors import BakeError
    if not any(s.spacetime_sketch.show_line for s in bpy.data.scenes):
        return []
    filled = []
    for arm, item in store.stored_motions():
        key, token = (arm.name, item.name), item.baked
        if (not token and key not in _legacy) or token in _cache.get(key, ()) or (*key, token) in _tried \
                or not _visible(arm):
            continue
        try:
            remember(*operations.preview(bpy.context, arm, item.name), token=token)
        except BakeError:
            _tried.add((*key, token))
        else:
            filled.append(key)
    return filled


def _fill_later():
    fill()
    return None


def forget():
    """Drops everything kept (a file loaded: its motions' tokens are another session's)."""
    _cache.clear()
    _redraw()


def _item(arm_name, motion):
    """The stored motion (its PropertyGroup), or None."""
    arm = bpy.data.objects.get(arm_name)
    return arm.spacetime_sketch.motions.get(motion) if arm is not None and arm.type == 'ARMATURE' else None


def shown(arm_name, motion):
    """What is drawn of a motion as it is now: the bake whose token it holds (None: no such motion,
    no bake, or one not solved for the overlay yet)."""
    item = _item(arm_name, motion)
    history = _cache.get((arm_name, motion))
    return history.get(item.baked) if item is not None and history else None


def _redraw():
    wm = getattr(bpy.context, "window_manager", None)
    for window in (wm.windows if wm is not None else ()):
        for area in window.screen.areas:
            if area.type == 'VIEW_3D':
                area.tag_redraw()


def _visible(arm):
    try:
        return arm.visible_get()
    except RuntimeError:  # (not in the view layer)
        return False


def _batches(entry):
    """The path's GPU batches, made once per bake, as few as can be (each draw call costs a redraw
    its Python and its GPU state): the path's one-pixel lines and its ticks, each in one batch
    coloured per vertex by behaviour (one-pixel lines: wide lines cost a software renderer 0.1 ms a
    redraw for 250 frames), the keys' intervals, the keys' points, the waves' windows and the
    contacts' points, one batch each."""
    from gpu_extras.batch import batch_for_shader
    import gpu
    line_shader = gpu.shader.from_builtin('POLYLINE_UNIFORM_COLOR')
    flat_shader = gpu.shader.from_builtin('FLAT_COLOR')  # (the path: one-pixel lines, as Motion Paths draw it)
    flat_points, point_shader = compat.point_shaders()
    out = []
    frames = np.arange(entry.frames[0], entry.frames[1] + 1, dtype=float)
    centre = entry.centre_ws.astype(np.float32)
    colours = np.array([BEHAVIOUR.get(b, BEHAVIOUR["path"]) for b in entry.behaviours], np.float32)
    same = np.flatnonzero(np.array([a == b for a, b in zip(entry.behaviours[:-1], entry.behaviours[1:])], bool))
    if len(same):  # (a segment between two frames of one behaviour, in its colour)
        segments = np.stack([centre[same], centre[same + 1]], axis=1).reshape(-1, 3)
        out.append((flat_shader, batch_for_shader(flat_shader, 'LINES', {"pos": segments,
                                                                         "color": np.repeat(colours[same], 2, axis=0)}),
                    None, None, None))
    out.append((flat_points, batch_for_shader(flat_points, 'POINTS', {"pos": centre, "color": colours}), None, None, 5.0))

    def segments_within(windows):
        idx = [np.flatnonzero(inside[:-1] & inside[1:])
               for inside in ((frames >= first) & (frames <= last) for first, last in windows)]
        idx = np.concatenate(idx) if idx else np.zeros(0, int)
        return np.stack([centre[idx], centre[idx + 1]], axis=1).reshape(-1, 3) if len(idx) else None

    def at(frame_list):
        return centre[[entry.index(f) for f in frame_list]]

    keys = segments_within([(first, last) for _, first, last in entry.keys])
    if keys is not None:
        out.append((line_shader, batch_for_shader(line_shader, 'LINES', {"pos": keys}), KEY, 5.0, None))
    if entry.keys:
        out.append((point_shader, batch_for_shader(point_shader, 'POINTS', {"pos": at([k[0] for k in entry.keys])}),
                    KEY, None, 12.0))
    waves = segments_within(entry.waves)
    if waves is not None:
        out.append((line_shader, batch_for_shader(line_shader, 'LINES', {"pos": waves}), WAVE, 3.0, None))
    if entry.contacts:
        out.append((point_shader, batch_for_shader(point_shader, 'POINTS', {"pos": at(entry.contacts)}), CONTACT, None,
                    11.0))
    if entry.loops:
        out.append((point_shader, batch_for_shader(point_shader, 'POINTS', {"pos": at([f for pair in entry.loops for f in pair])}),
                    LOOP, None, 9.0))
    return out


def _draw():
    import gpu
    from gpu_extras.batch import batch_for_shader
    context = bpy.context
    if not context.scene.spacetime_sketch.show_line:
        return
    region = context.region
    viewport = (region.width, region.height) if region is not None else (1, 1)
    frame = context.scene.frame_current
    gpu.state.blend_set('ALPHA')
    gpu.state.depth_test_set('NONE')
    line_shader = gpu.shader.from_builtin('POLYLINE_UNIFORM_COLOR')
    missing = False
    for (arm_name, motion), history in list(_cache.items()):
        item = _item(arm_name, motion)
        entry = history.get(item.baked) if item is not None else None
        if entry is None:  # (no bake, or one not kept: fill() solves it once, in a timer)
            missing = missing or (item is not None and (item.baked or (arm_name, motion) in _legacy)
                                  and (arm_name, motion, item.baked) not in _tried)
            continue
        if not _visible(bpy.data.objects[arm_name]):
            continue
        if entry.batches is None:
            entry.batches = _batches(entry)
        for shader, batch, colour, width, size in entry.batches:
            shader.bind()
            if colour is not None:
                shader.uniform_float("color", colour)
            if width is not None:
                shader.uniform_float("viewportSize", viewport)
                shader.uniform_float("lineWidth", width)
            elif size is not None:
                gpu.state.point_size_set(size)
            batch.draw(shader)
        k = entry.index(frame)
        batch = entry.line_batches.get(k)
        if batch is None:  # (playback draws each frame's line again: made once)
            batch = entry.line_batches[k] = batch_for_shader(line_shader, 'LINE_STRIP',
                                                             {"pos": entry.line_ws[k].astype(np.float32)})
        line_shader.bind()
        line_shader.uniform_float("color", LINE)
        line_shader.uniform_float("viewportSize", viewport)
        line_shader.uniform_float("lineWidth", 4.0)
        batch.draw(line_shader)
    gpu.state.point_size_set(1.0)
    gpu.state.blend_set('NONE')
    if missing and not bpy.app.timers.is_registered(_fill_later):
        bpy.app.timers.register(_fill_later, first_interval=0.0)


def sync(scene=None):
    """The draw handler there exactly while some scene shows the line (none in background mode)."""
    global _handle
    if bpy.app.background:
        return
    wanted = any(s.spacetime_sketch.show_line for s in bpy.data.scenes)
    if wanted and _handle is None:
        _handle = bpy.types.SpaceView3D.draw_handler_add(_draw, (), 'WINDOW', 'POST_VIEW')
    elif not wanted and _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, 'WINDOW')
        _handle = None
    if wanted and not bpy.app.timers.is_registered(_fill_later):
        bpy.app.timers.register(_fill_later, first_interval=0.0)
    _redraw()


def active():
    """Whether the draw handler is installed (for tests: none while the overlay is off)."""
    return _handle is not None


@bpy.app.handlers.persistent
def _loaded(_):
    from . import store
    forget()
    _tried.clear()
    _legacy.clear()
    _legacy.update((arm.name, item.name) for arm, item in store.stored_motions() if not item.baked)
    sync()


@bpy.app.handlers.persistent
def _undone(*_):
    """After undo or redo: the motions' tokens are the restored ones; redrawn (and any not kept
    solved) by the next draw."""
    _redraw()


def _overlay_popover(self, context):
    layout = self.layout
    layout.label(text="Space-Time Sketch")
    layout.prop(context.scene.spacetime_sketch, "show_line")


def register():
    bpy.app.handlers.load_post.append(_loaded)
    for handlers in (bpy.app.handlers.undo_post, bpy.app.handlers.redo_post):
        handlers.append(_undone)
    bpy.types.VIEW3D_PT_overlay.append(_overlay_popover)
    bpy.app.timers.register(sync, first_interval=0.0)  # (after the file's scenes are readable)


def unregister():
    global _handle
    for timer in (sync, _fill_later):
        if bpy.app.timers.is_registered(timer):
            bpy.app.timers.unregister(timer)
    bpy.types.VIEW3D_PT_overlay.remove(_overlay_popover)
    if _loaded in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_loaded)
    for handlers in (bpy.app.handlers.undo_post, bpy.app.handlers.redo_post):
        if _undone in handlers:
            handlers.remove(_undone)
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, 'WINDOW')
        _handle = None
    _cache.clear()
    _tried.clear()
    _legacy.clear()
