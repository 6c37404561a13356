# SPDX-License-Identifier: GPL-3.0-or-later
"""Everything a user can do to a motion, as functions: the panel's operators and the command
line's commands both call these, so a script can do headless whatever the GUI can.

Each operation reads the stored motions (store.read: all checked), works on plain motion.Motion
objects, and when it bakes, runs the three steps: gather (the scene into arrays), start (the core,
in the background), commit (keys and settings written); the motion is stored last. Bad input
raises BakeError with one line, and nothing has changed then: an edit that must re-bake is stored
only once its bake has gone through.
"""

from dataclasses import replace
import math

import bpy

from . import compat, overlay, store, watch
from . import motion as M
from .chain import check_frames, resolve_body_line
from .commit import SolveInSteps, check, commit, solve
from .commit import preview as solved_only
from .errors import BakeError
from .gather import _object, bones_moving, gather, line_joints, resolve_camera


def armature(name):
    return _object(name, 'ARMATURE', "armature")


def settings_from(**words):
    """Settings from keyword words (the command line's and the panel's names); BakeError for a word
    that is not a setting or a value that is not allowed."""
    fields = set(M.Settings.__dataclass_fields__)
    unknown = set(words) - fields
    if unknown:
        raise BakeError(f"{sorted(unknown)[0]!r} is not a bake setting (the settings: {', '.join(sorted(fields))})")
    s = replace(M.Settings(), **{k: v for k, v in words.items() if v is not None})
    if s.max_stretch == float("inf"):  # no clamp
        s = replace(s, max_stretch=None)
    for setting, allowed in M.CHOICES.items():
        if getattr(s, setting) not in allowed:
            raise BakeError(f"{setting} must be one of {', '.join(allowed)}, not {getattr(s, setting)!r}")
    return s


def _keyed(g):
    """The bones a gathered motion keys."""
    return list(g.spine.controls) if g.spine is not None else [b.name for b in g.chain]


def _secondaries(context, arm, g):
    """The motion's secondary lines gathered (each checked, as far as it can be before the motion's
    keys are written: its bones, strokes, camera and loop) with which of the two keys shared bones:
    [(layer, its motion, gathered now, wins)]. BakeError for a line sharing bones nobody wins."""
    out = []
    main = set(_keyed(g))
    for layer in g.secondaries:
        if layer.secondary.continues and g.use_keys:
            raise BakeError(f"the secondary line {layer.secondary.from_bone}..{layer.secondary.to_bone} of layer "
                            f"{layer.name!r} continues the line of motion {g.motion.name!r} along its space-time "
                            "curve, but that motion's base is key lines: draw its base as one stroke")
        sub = M.secondary_motion(g.motion, layer, g.frames)
        if layer.secondary.continues:
            sub = _continuing(arm, g.motion, sub)
        sg = gather(context, M.as_stored(sub), arm)
        check(sg)  # (the core's checks, before anything is written)
        if layer.secondary.mirror:
            mirrored = _mirror_names(arm, _keyed(sg), f"the mirror of the secondary line of layer {layer.name!r}")
            shared_mirror = sorted(main & set(mirrored.values()))
            if shared_mirror:
                raise BakeError(f"the mirror of the secondary line of layer {layer.name!r} would key "
                                f"{', '.join(shared_mirror)}, bones of motion {g.motion.name!r}: mirror another line")
        shared = sorted(main & set(_keyed(sg)))
        wins = layer.secondary.wins
        if shared and not wins:
            raise BakeError(f"the secondary line {layer.secondary.from_bone}..{layer.secondary.to_bone} of layer "
                            f"{layer.name!r} shares the bones {', '.join(shared)} with motion {g.motion.name!r}: say "
                            "which line keys them (Shared Bones in the panel, --wins main|secondary)")
        out.append((layer, sub, wins if shared else ""))
    return out


# A pose mirrored across the armature's X axis, in a bone's own channels (its mirror bone's rest
# being the mirror image, as Blender's Symmetrize makes it): each channel's sign.
_MIRROR_SIGNS = {"rotation_quaternion": (1, 1, -1, -1), "rotation_euler": (1, -1, -1),
                 "rotation_axis_angle": (1, 1, -1, -1), "location": (-1, 1, 1), "scale": (1, 1, 1)}


def _mirror_names(arm, names, what):
    """{bone: its mirror bone (.L <-> .R, Blender's flip_name)} for bones of the armature; BakeError
    naming a bone with no mirror."""
    out = {}
    for name in names:
        flipped = bpy.utils.flip_name(name)
        if flipped == name or flipped not in arm.data.bones:
            raise BakeError(f"{what}: bone {name!r} has no mirror bone ({flipped!r} is not a bone of "
                            f"{arm.name!r}): name the line by its .L or .R bones")
        out[name] = flipped
    return out


def _write_mirrored(arm, mirrored, frames):
    """Keys the mirror bones with their bones' keys over the frames, mirrored (_MIRROR_SIGNS): each
    F-curve's keys (frames, values, handles, interpolation) copied with its sign, in bulk."""
    import numpy as np
    from .keys import replace_keys_bezier_many, replace_keys_many
    action, slot, to_action = compat.key_target(arm, f"{arm.name}Action")
    channels = compat.Channels(action, slot)
    lo, hi = (float(v) for v in to_action(np.array(frames, dtype=np.float64)))
    lo, hi = min(lo, hi), max(lo, hi)
    for source in list(channels.all()):
        path = source.data_path
        bone = next((b for b in mirrored if path.startswith(f'pose.bones["{bpy.utils.escape_identifier(b)}"].')), None)
        prop = path.rsplit(".", 1)[1]
        if bone is None or prop not in _MIRROR_SIGNS:
            continue
        sign = _MIRROR_SIGNS[prop][source.array_index]
        points = source.keyframe_points
        n = len(points)
        co, left, right = np.empty(2 * n), np.empty(2 * n), np.empty(2 * n)
        points.foreach_get("co", co)
        points.foreach_get("handle_left", left)
        points.foreach_get("handle_right", right)
        co, left, right = co.reshape(-1, 2), left.reshape(-1, 2), right.reshape(-1, 2)
        inside = (co[:, 0] >= lo - 0.5) & (co[:, 0] <= hi + 0.5)
        if not inside.any():
            continue
        target_path = f'pose.bones["{bpy.utils.escape_identifier(mirrored[bone])}"].{prop}'
        target = channels.ensure(target_path, source.array_index, mirrored[bone])
        linear = all(points[k].interpolation == 'LINEAR' for k in np.flatnonzero(inside))
        if linear:
            replace_keys_many([target], co[inside, 0], sign * co[inside, 1][None])
        else:
            flip = np.array([1.0, sign])
            replace_keys_bezier_many([target], co[inside, 0], sign * co[inside, 1][None], (left[inside] * flip)[None],
                                     (right[inside] * flip)[None])
    pose = arm.pose.bones
    for bone, mirror in mirrored.items():
        pose[mirror].rotation_mode = pose[bone].rotation_mode


def _bake(context, arm, motion, check_first=False):
    """Gathers, solves and commits a motion of `arm` (stored or not yet), then its secondary lines
    (each on the motion's keys just written: its parent moves with them), then stores it (brought
    up to date). Returns the BakeSummary."""
    stored = M.as_stored(motion)
    g = gather(context, stored, arm, scene_follows=scene_follows(context.scene, arm, motion.name))
    secondaries = _secondaries(context, arm, g) if g.secondaries else []
    return _written(context, arm, stored, g, secondaries, _start_main(g, secondaries, check_first))


def _written(context, arm, stored, g, secondaries, pending):
    """A gathered motion's solve (pending: _start_main's) written: its keys, then its secondary lines'
    (_bake_secondaries), then the motion stored. Returns the BakeSummary."""
    summary = commit(g, pending)
    _bake_secondaries(context, arm, stored, secondaries, summary)
    store.write(arm, g.motion)
    watch.stamp(arm, g.motion.name)
    _fit_scene(context.scene, arm, g.motion.name, summary)
    overlay.remember(g, summary, store.mark_baked(arm, g.motion.name, summary.frames, summary.timing_notice))
    return summary


def scene_follows(scene, arm, name):
    """Whether the scene's playback range follows motion `name` of `arm`: Quick Start's motion
    (fit_scene), the scene's only one, at its first bake, and after it while the scene's range is
    still the one its last bake set (so that a redrawing a little slower than the first is not
    refused for running past the range the first set). Once the range is changed by hand, or
    another motion is made, the scene's range is left alone."""
    item = arm.spacetime_sketch.motions.get(name)
    if item is None or not item.fit_scene:
        return False
    if sum(1 for a, _ in store.stored_motions() if a.name in scene.objects) != 1:
        return False
    return not item.baked or (scene.frame_start, scene.frame_end) == tuple(item.baked_frames)


def _fit_scene(scene, arm, name, summary):
    """The scene's playback range set to the motion's when it follows it (scene_follows; said in
    the summary, in the bake's undo step). Called before the motion's bake token and frames are
    stamped."""
    was = (scene.frame_start, scene.frame_end)
    if not scene_follows(scene, arm, name) or tuple(summary.frames) == was:
        return
    scene.frame_start, scene.frame_end = summary.frames  # (a start past the end pushes the end; then set)
    summary.scene_range = (was, tuple(summary.frames))


def _line_ends_as(arm, from_bone, to_bone):
    """A body line's two end points (its first joint, its last one, as the core takes them) at rest,
    armature space."""
    import numpy as np
    joints, _ = line_joints(arm, from_bone, to_bone)
    bones = arm.data.bones
    return tuple(np.array(bones[b].tail_local if end == "tail" else bones[b].head_local) for b, end in
                 (joints[0], joints[-1]))


def _continuing(arm, motion, sub):
    """A continuing line's motion turned, if need be, so that its To end is the one that meets the
    main line's From end (a tail named base to tip, as a selection names it, runs tip to base)."""
    main_start, _ = _line_ends_as(arm, motion.from_bone, motion.to_bone)
    start, end = _line_ends_as(arm, sub.from_bone, sub.to_bone)
    import numpy as np
    if np.linalg.norm(start - main_start) < np.linalg.norm(end - main_start):
        return replace(sub, from_bone=sub.to_bone, to_bone=sub.from_bone)
    return sub


class _Solved:
    """A started bake whose result is taken before commit (to check it before anything is written)
    and given to commit again."""

    def __init__(self, pending):
        self._pending, self._result = pending, None

    def result(self):
        if self._result is None:
            self._result = self._pending.result()
        return self._result

    def constant_channels(self):
        return self._pending.constant_channels()


def _start_main(g, secondaries, check_first=False, pending=None):
    """solve() for a motion with secondary lines (_secondaries'): when one continues the motion's line
    along its curve, the motion's solve is taken first and refused (nothing written yet) unless it
    follows the curve throughout. pending: the solve already started (SolveInSteps.finish())."""
    if pending is None:
        pending = solve(g, check_first=check_first or bool(secondaries))
    continuing = [layer for layer, _, _ in secondaries if layer.secondary.continues]
    if not continuing:
        return pending
    solved = _Solved(pending)
    try:
        parts = solved.result().get("parts", [])
    except ValueError:
        return solved  # (commit says why)
    other = next((p for p in parts if p["behavior"] != "path"), None)
    if other is not None:
        span = g.frames[1] - g.frames[0]
        first, last = (round(g.frames[0] + t * span, 1) for t in (other["t_begin"], other["t_end"]))
        sec = continuing[0].secondary
        raise BakeError(f"the secondary line {sec.from_bone}..{sec.to_bone} of layer {continuing[0].name!r} continues "
                        f"the line of motion {g.motion.name!r} along its curve, but that motion does a "
                        f"{other['behavior']} at frames {first:g}-{last:g}: a continuing line follows path following "
                        "only (set the motion's Behavior to Path)")
    return solved


def _bake_secondaries(context, arm, stored, secondaries, summary):
    """Bakes a motion's secondary lines (_secondaries') once its own keys are written: each gathered
    again on them (its parent moves with them); where the motion wins the bones both drive, its
    keys are written again after. A line continuing the motion's follows it behind its body
    (summary.body_ratio). Notes each in the motion's summary."""
    # (the main line's bones as its keys put them: no stepping through the frames; none to bake: not made)
    known = summary.poses_as() if secondaries else {}
    for layer, sub, wins in secondaries:
        if layer.secondary.continues:
            sub = _continuing(arm, stored, M.secondary_motion(stored, layer, summary.frames,
                                                              trail_behind=summary.body_ratio))
        sg = gather(context, M.as_stored(sub), arm, known_poses=known)
        done = commit(sg, solve(sg, check_first=True))
        if wins == "main":  # (the motion's keys written again over the bones both drive)
            again = gather(context, stored, arm)
            commit(again, solve(again, check_first=True))
        summary.notes.append(f"baked the secondary line {sub.from_bone}..{sub.to_bone} of layer {layer.name!r}: "
                             f"{done.line()}")
        if layer.secondary.mirror:
            mirrored = _mirror_names(arm, _keyed(sg), f"the mirror of layer {layer.name!r}")
            _write_mirrored(arm, mirrored, sg.frames)
            summary.notes.append(f"keyed its mirror line {', '.join(mirrored.values())}, mirrored across the "
                                 "armature's X axis")


def _check_new_name(arm, name, replace_existing):
    if name in store.names(arm) and not replace_existing:
        raise BakeError(f"armature {arm.name!r} already has a motion named {name!r}: pass --replace to replace it, "
                        "or --motion NAME to make another")


def _new(context, stroke, armature_name, from_bone, to_bone, camera, frames, motion, replace_existing, settings,
         range_mode=None, start=None):
    scene = context.scene
    gp = _object(stroke, 'GREASEPENCIL', "stroke")
    arm = armature(armature_name)
    if camera:
        _object(camera, 'CAMERA', "camera")
    if frames is not None:
        check_frames(*frames)
    s = settings_from(**settings)
    store.read(arm)  # the motions already there must be readable before one is added
    resolve_body_line({b.name: (b.parent.name if b.parent else None) for b in arm.data.bones}, from_bone, to_bone,
                      f"armature {arm.name!r}")
    name = motion or M.default_name(from_bone, to_bone)
    _check_new_name(arm, name, replace_existing)
    if range_mode is not None and range_mode not in M.RANGES:
        raise BakeError(f"a motion's range must be one of {', '.join(M.RANGES)}, not {range_mode!r}")
    gp_layer, keyframe = compat.active_layer(gp, scene.frame_current)
    return arm, M.new_motion(name, from_bone, to_bone, gp.name, gp_layer, keyframe, camera=camera, frames=frames,
                             settings=s, range=range_mode, start=scene.frame_start if start is None else start)


def bake_new(context, stroke, armature_name, from_bone, to_bone, camera="", frames=None, motion=None, range_mode=None,
            start=None,              replace_existing=False, **settings):
    """The command line's `bake` (and the panel's first Bake): a new motion of armature
    `armature_name` whose base is the last stroke of the Grease Pencil object's active layer in
    the drawing shown at the current frame, stored (as `motion`, default: after the body line;
    replacing one of that name only when asked) once it is baked. Its frames: `frames` (a range of
    its own), else `range_mode` ("auto" by default: as long as the drawing when it has pen timing,
    from `start`, the scene's start by default; else the scene's range). Returns the BakeSummary."""
    arm, new = _new(context, stroke, armature_name, from_bone, to_bone, camera, frames, motion, replace_existing,
                    settings, range_mode, start)
    summary = _bake(context, arm, new)
    arm.spacetime_sketch.active_motion = store.names(arm).index(new.name)
    return summary


def create_motion(context, stroke, armature_name, from_bone, to_bone, camera="", frames=None, motion=None, range_mode=None,
            start=None,                   replace_existing=False, **settings):
    """As bake_new, but the motion is only stored (the panel's New Motion: set it up, then Bake).
    Returns its name."""
    arm, new = _new(context, stroke, armature_name, from_bone, to_bone, camera, frames, motion, replace_existing,
                    settings, range_mode, start)
    index = store.write(arm, M.as_stored(new))
    arm.spacetime_sketch.active_motion = index
    return new.name


def rebake(context, arm, name):
    """Bakes a stored motion again (from the strokes as they are now)."""
    return _bake(context, arm, store.read_motion(arm, name))


def preview(context, arm, name):
    """A stored motion solved from its strokes as they are now, nothing written: (gathered, its
    BakeSummary) for the overlay (commit.preview). BakeError when it cannot be baked."""
    g = gather(context, M.as_stored(store.read_motion(arm, name)), arm)
    return g, solved_only(g)


# A bake in steps solves this many frames a step: a few hundred, some hundredths of a second at the
# most (a 32-bone line solves 250 frames in well under Live's 16 ms), so that Esc is answered at once.
STEP_FRAMES = 500


def rebake_steps(context, arm, name, step_frames=STEP_FRAMES):
    """rebake a few frames at a time, for a bake that shows its progress and can be cancelled: a
    generator that gathers and checks the motion (BakeError: nothing written) and yields its
    number of frames, then solves them step_frames at a time, yielding how many are solved after
    each step, and last writes the motion (keys, secondary lines, the stored motion) and returns
    its BakeSummary. Nothing is written before that last step: stopped earlier, everything is as it
    was. The keys are rebake's to the bit."""
    stored = M.as_stored(store.read_motion(arm, name))
    g = gather(context, stored, arm)
    secondaries = _secondaries(context, arm, g) if g.secondaries else []
    stepped = SolveInSteps(g)
    yield stepped.frames
    while stepped.solved < stepped.frames:
        yield stepped.solve_next(step_frames)
    return _written(context, arm, stored, g, secondaries, _start_main(g, secondaries, pending=stepped.finish()))


def _bones_of(arm, motion):
    return resolve_body_line({b.name: (b.parent.name if b.parent else None) for b in arm.data.bones},
                             motion.from_bone, motion.to_bone, f"armature {arm.name!r}")[0]


def _in_dependency_order(arm, motions, gathered):
    """The motions of one armature (gathered: {name: its Gathered}), each after those that key the
    bones its line hangs from (a tail after the spine it hangs off, a neck and head after the spine
    carrying the neck's base), otherwise in their order."""
    keyed = {m.name: set(_keyed(gathered[m.name])) for m in motions}
    def hangs_from(g):  # the bones whose keys may move what the line hangs from
        parent = arm.data.bones[g.names[g.common]].parent
        return set(bones_moving(arm, parent.name)) if parent is not None else set()
    above = {m.name: hangs_from(gathered[m.name]) for m in motions}
    done, ordered = set(), []
    while len(ordered) < len(motions):
        ready = [m for m in motions if m.name not in done
                 and not any(keyed[o.name] & above[m.name] for o in motions if o.name not in done and o.name != m.name)]
        m = ready[0] if ready else next(m for m in motions if m.name not in done)  # (a cycle: stored order)
        ordered.append(m)
        done.add(m.name)
    return ordered


def rebake_all(context, armatures):
    """Bakes every stored motion of the given armature objects, each armature's motions after those
    that move what they hang from. Every motion is read, gathered and checked by the core before any
    is written, so bad input changes nothing; each is then gathered again just before it is written
    (on the keys written before it: a line on a moving parent). Two motions of one armature that
    drive one bone are refused (the later would overwrite the earlier's keys). Returns the
    BakeSummary of each, in the order baked."""
    steps = rebake_all_steps(context, armatures)
    next(steps)  # (the checks)
    return [summary for _, _, summary in steps]


def rebake_all_steps(context, armatures):
    """rebake_all one motion at a time, for a bake that shows its progress and can be cancelled: a
    generator that checks every motion first (BakeError: nothing written) and yields the number of
    motions to bake and their frames in all, then yields (armature, motion name, BakeSummary) after
    writing each. Stopped half-way, the motions already written stay written (transaction.Snapshot
    puts them back)."""
    todo, gathered_frames = [], []
    for arm in armatures:
        motions = store.read(arm)
        driven = {}
        for m in motions:
            for bone in _bones_of(arm, m):
                if bone in driven:
                    raise BakeError(f"motions {driven[bone]!r} and {m.name!r} of armature {arm.name!r} both drive bone "
                                    f"{bone!r}: one of them would overwrite the other's keys; bake them one at a time, "
                                    "or give them body lines that do not share bones")
                driven[bone] = m.name
        gathered, keying = {}, {}
        for m in motions:  # every one checked first
            g = gathered[m.name] = gather(context, M.as_stored(m), arm)
            check(g)
            for bone in _keyed(g):  # (lines named apart that key the same controls)
                if keying.setdefault(bone, m.name) != m.name:
                    raise BakeError(f"motions {keying[bone]!r} and {m.name!r} of armature {arm.name!r} both key "
                                    f"bone {bone!r}: one of them would overwrite the other's keys; bake them one at "
                                    "a time, or give them body lines moved by other controls")
        todo += [(arm, M.as_stored(m), _secondaries(context, arm, gathered[m.name]) if gathered[m.name].secondaries
                  else []) for m in _in_dependency_order(arm, motions, gathered)]
        gathered_frames += [g.frames[1] - g.frames[0] + 1 for g in gathered.values()]
    yield len(todo), sum(gathered_frames)
    for arm, m, secondaries in todo:
        g = gather(context, m, arm)
        yield arm, m.name, _written(context, arm, m, g, secondaries, _start_main(g, secondaries, check_first=True))


def _edit(context, arm, name, change, bake=True):
    """Applies change(motion) -> motion to a stored motion; with bake, the edited motion is baked and
    stored only if its bake goes through."""
    motion = store.read_motion(arm, name)
    edited = change(motion)
    M.validate(M.as_stored(edited))
    M.check_layers_apart(edited)
    if bake:
        return _bake(context, arm, edited)
    store.write(arm, M.as_stored(edited), index=store.names(arm).index(name))
    return None


def _over_sketch_layer(motion, gp_name, gp_layer):
    """The motion's over-sketch layer on that Grease Pencil layer, or None."""
    return next((layer for layer in motion.layers[1:]
                 if layer.kind == M.OVERSKETCH and layer.stroke == gp_name and layer.gp_layer == gp_layer), None)


def _gp_layer(gp, name):
    """Layer `name` of Grease Pencil object gp (its active layer when name is empty); BakeError when
    it has none of that name."""
    lay = compat.find_layer(gp, name) if name else compat.find_layer(gp, gp.data.layers.active.name)
    if lay is None:
        raise BakeError(f"Grease Pencil object {gp.name!r} has no layer named {name!r}")
    return lay


def add_key(context, arm, name, stroke, gp_layer, frame, interval=None, time="frame", relative=False,
            replace_existing=False):
    """Over-sketching: the stroke drawn at `frame` on Grease Pencil layer `gp_layer` of `stroke`
    becomes a key of the motion (on its over-sketch layer for that Grease Pencil layer, made when
    missing), and the motion is baked again. A key already at that frame (one a bake took up from
    its keyframe) gets these settings only with replace_existing."""
    gp = _object(stroke, 'GREASEPENCIL', "stroke")
    lay = _gp_layer(gp, gp_layer)
    if compat.read_keyframe_stroke(gp, lay, frame) is None:
        raise BakeError(f"layer {lay.name!r} of {gp.name!r} has no stroke at frame {frame}: draw the key on that "
                        "frame first")
    if time not in M.KEY_TIMES:
        raise BakeError(f"a key's time must be one of {', '.join(M.KEY_TIMES)}, not {time!r}")
    before, after = M.interval_offsets(frame, interval) if interval is not None else (None, None)

    def change(motion):  # (a key outside the motion's frames is refused by the bake)
        layer = _over_sketch_layer(motion, gp.name, lay.name)
        if layer is None:
            layer = M.Layer(name=M.unique_name(lay.name, {x.name for x in motion.layers}), kind=M.OVERSKETCH,
                            stroke=gp.name, gp_layer=lay.name)
            layers = motion.layers + [layer]
        else:
            layers = list(motion.layers)
        if any(k.frame == frame for k in layer.keys) and not replace_existing:
            raise BakeError(f"layer {layer.name!r} of motion {motion.name!r} already has a key at frame {frame}: two "
                            "keys cannot share a frame on one layer (pass --replace to give it these settings)")
        key = M.KeySettings(frame=frame, before=before, after=after, time=time, relative=relative)
        kept = [k for k in layer.keys if k.frame != frame]
        new_layer = replace(layer, keys=sorted(kept + [key], key=lambda k: k.frame))
        layers[layers.index(layer)] = new_layer
        return replace(motion, layers=layers)
    return _edit(context, arm, name, change)


def add_wave(context, arm, name, stroke, gp_layer=None, frame=None, cycles=None, frames_per_cycle=None,
             travel="head-to-tail", amplitude=1.0, interval=None, ease=0.0, replace_existing=False):
    """A wave curve (paper Sec. 5.2): the last stroke of Grease Pencil layer `gp_layer` of `stroke`
    at keyframe `frame` (default: its only keyframe with a stroke) becomes a wave layer on top of the
    motion's stack, travelling through the line underneath `cycles` times over the motion's range
    (or once every `frames_per_cycle` frames), scaled by `amplitude`, over `interval` (frames A, B;
    default: the whole range) eased in and out over `ease` frames; then the motion is baked again.
    A wave layer already on that Grease Pencil layer gets these settings only with replace_existing."""
    gp = _object(stroke, 'GREASEPENCIL', "stroke")
    lay = _gp_layer(gp, gp_layer)
    if frame is None:
        drawn = list(compat.stroke_frames(gp, lay))
        if len(drawn) != 1:
            raise BakeError(f"layer {lay.name!r} of {gp.name!r} has {len(drawn)} keyframes with strokes: say which one "
                            "holds the wave (--frame)")
        frame = int(drawn[0])
    if compat.read_keyframe_stroke(gp, lay, frame) is None:
        raise BakeError(f"layer {lay.name!r} of {gp.name!r} has no stroke at frame {frame}: draw the wave there first")
    if cycles is not None and frames_per_cycle is not None:
        raise BakeError("a wave takes its cycles over the range or its frames per cycle, not both")
    wave = M.WaveSettings(cycles=1.0 if cycles is None else float(cycles),
                          frames_per_cycle=None if frames_per_cycle is None else float(frames_per_cycle),
                          travel=travel, amplitude=float(amplitude),
                          start=None if interval is None else float(interval[0]),
                          end=None if interval is None else float(interval[1]), ease=float(ease))
    M.check_wave(wave, f"the wave on layer {lay.name!r} of {gp.name!r}")

    def change(motion):
        existing = next((x for x in motion.layers[1:] if x.kind == M.WAVE and x.stroke == gp.name
                         and x.gp_layer == lay.name), None)
        layers = list(motion.layers)
        if existing is not None:
            if not replace_existing:
                raise BakeError(f"motion {motion.name!r} already has the wave layer {existing.name!r} on layer "
                                f"{lay.name!r} of {gp.name!r} (pass --replace to give it these settings)")
            layers[layers.index(existing)] = replace(existing, frame=frame, wave=wave)
        else:
            layers.append(M.Layer(name=M.unique_name(lay.name, {x.name for x in motion.layers}), kind=M.WAVE,
                                  stroke=gp.name, gp_layer=lay.name, frame=frame, wave=wave))
        return replace(motion, layers=layers)
    return _edit(context, arm, name, change)


def _put_cans(context, arm, name, added, layer_name, bake):
    """Cans put on the motion's twist layer `layer_name` (made on top of its stack when missing; a can
    at the same place and frame replaced), the motion then baked unless bake is False."""
    for can in added:
        M.check_can(can, f"the twist layer {layer_name!r}")

    def change(motion):
        layers = list(motion.layers)
        existing = next((x for x in layers[1:] if x.name == layer_name), None)
        if existing is not None and existing.kind != M.TWIST:
            raise BakeError(f"layer {layer_name!r} of motion {motion.name!r} is a {existing.kind} layer, not a twist "
                            "layer: name another (--layer NAME)")
        if existing is None:
            layers.append(M.Layer(name=layer_name, kind=M.TWIST, stroke="", gp_layer="", stroke_found=False,
                                  cans=M.with_cans([], added)))
        else:
            layers[layers.index(existing)] = replace(existing, cans=M.with_cans(existing.cans, added))
        return replace(motion, layers=layers)
    return _edit(context, arm, name, change, bake)


def add_twist(context, arm, name, cans, layer_name="Twist"):
    """Twist with the two cans (paper Sec. 5.3): cans (s along the body line from 0 at its From end
    to 1 at its To end, frame, angle in degrees) put on the motion's twist layer `layer_name` (made
    on top of its stack when missing; a can at the same place and frame is replaced), and the
    motion baked again: each bone rolls about its own axis by the cans' twist at its middle. A can
    given as (s, None, degrees, u) sits at the point u of the space-time curve (a fraction of its
    length): its frame is when the body's middle passes there, found at each bake."""
    if not cans:
        raise BakeError("a twist needs at least one can (--at S@FRAME:DEGREES)")
    added = []
    for can in cans:
        s, frame, degrees = can[:3]
        u = float(can[3]) if len(can) > 3 and can[3] is not None else None
        # (a can at a point of the curve: a stand-in frame, distinct per point, until the bake finds its own)
        added.append(M.Can(s=float(s), frame=float(frame) if u is None else 1.0 + u, angle=math.radians(float(degrees)),
                           u=u))
    return _put_cans(context, arm, name, added, layer_name, bake=True)


def add_twist_can(context, arm, name, can, layer_name="Twist"):
    """The panel's Add Twist Can: one can (s, frame, angle in radians) put on twist layer `layer_name`
    (made when missing), stored without baking (its roll is set next, then Bake)."""
    added = M.Can(s=float(can[0]), frame=float(can[1]), angle=float(can[2]))
    return _put_cans(context, arm, name, [added], layer_name, bake=False)


def remove_twist_can(context, arm, name, layer_name, s, frame):
    """Removes the can at (s, frame) of twist layer `layer_name`, and bakes the motion again."""
    def change(motion):
        layers = list(motion.layers)
        layer = motion.layer(layer_name)
        kept = [c for c in layer.cans if not (abs(c.s - s) < 1e-6 and abs(c.frame - frame) < 1e-6)]
        if len(kept) == len(layer.cans):
            raise BakeError(f"the twist layer {layer_name!r} has no can at {s:g}@{frame:g}")
        layers[layers.index(layer)] = replace(layer, cans=kept)
        return replace(motion, layers=layers)
    return _edit(context, arm, name, change)


def add_secondary(context, arm, name, from_bone, to_bone, stroke, gp_layer, camera="", loop=0.0, wins="",
                  layer_name=None, replace_existing=False, mirror=False, bake=True, continues=False,
                  follow_body=False):
    """A secondary line (paper Sec. 5.4): body line from_bone..to_bone of the same armature, driven by
    the key lines on Grease Pencil layer `gp_layer` of `stroke` (one per keyframe) drawn through
    `camera` ("" the motion's), over the motion's frames and synchronised with it, looping every
    `loop` frames (0: no loop); `wins` says which line keys bones both drive. With `continues`, it
    has no strokes of its own (stroke, gp_layer and camera unused): it continues the motion's line
    behind it along the motion's space-time curve, later in time (a tail behind the spine). With
    `follow_body`, its key lines are drawn relative to what it hangs from and travel with it. Made a
    layer of the motion (named after its body line) and baked with it (only stored with bake False)."""
    if continues:
        if camera or loop:
            raise BakeError("a continuing line follows the motion's curve through the motion's camera: it takes no "
                            "camera or loop of its own")
        base = store.read_motion(arm, name).layers[0]
        stroke, gp_layer = base.stroke, base.gp_layer
    gp = _object(stroke, 'GREASEPENCIL', "stroke")
    lay = _gp_layer(gp, gp_layer)
    if camera:
        _object(camera, 'CAMERA', "camera")
    if wins not in M.WINS:
        raise BakeError(f"a secondary line's shared bones are won by main or secondary, not {wins!r}")
    if not (loop >= 0.0):
        raise BakeError(f"a secondary line's loop must be 0 frames or more, not {loop}")
    resolve_body_line({b.name: (b.parent.name if b.parent else None) for b in arm.data.bones}, from_bone, to_bone,
                      f"armature {arm.name!r}")
    sec = M.SecondarySettings(from_bone=from_bone, to_bone=to_bone, camera=camera or "", loop=float(loop), wins=wins,
                              mirror=bool(mirror), continues=bool(continues), follow_body=bool(follow_body))
    wanted = layer_name or M.default_name(from_bone, to_bone)

    def change(motion):
        layers = list(motion.layers)
        existing = next((x for x in layers[1:] if x.name == wanted), None)
        if existing is not None and not (replace_existing and existing.kind == M.SECONDARY):
            raise BakeError(f"motion {motion.name!r} already has a layer named {wanted!r}"
                            + (" (pass --replace to give it this line)" if existing.kind == M.SECONDARY else ""))
        layer = M.Layer(name=wanted, kind=M.SECONDARY, stroke=gp.name, gp_layer=lay.name, secondary=sec)
        if existing is not None:
            layers[layers.index(existing)] = layer
        else:
            layers.append(layer)
        return replace(motion, layers=layers)
    return _edit(context, arm, name, change, bake)


def add_secondary_layer(context, arm, name, from_bone, to_bone, stroke, gp_layer):
    """The panel's Add Secondary Line: the layer (named after its body line, made unique) stored, not
    baked: its key lines are drawn next. Returns its name."""
    motion = store.read_motion(arm, name)
    new_name = M.unique_name(M.default_name(from_bone, to_bone), {x.name for x in motion.layers})
    add_secondary(context, arm, name, from_bone, to_bone, stroke, gp_layer, layer_name=new_name, bake=False)
    return new_name


def copy_motion(context, arm, name, target, from_bone, to_bone, new_name=None, share_strokes=False,
                replace_existing=False):
    """One motion, any character: a stored motion copied to another armature (or body line) with its
    layers and settings, and baked there. Its strokes are copied too (each Grease Pencil object
    the motion refers to, once), so the two motions evolve apart; share_strokes keeps them shared."""
    motion = store.read_motion(arm, name)
    store.read(target)
    new_name = new_name or M.default_name(from_bone, to_bone)
    if target == arm and new_name == name:
        raise BakeError(f"the copy of motion {name!r} needs another name on the same armature (--name NEW)")
    _check_new_name(target, new_name, replace_existing)
    renamed, made = {}, []
    try:
        if not share_strokes:
            for stroke in dict.fromkeys(layer.stroke for layer in motion.layers if layer.kind not in M.NO_STROKES):
                source = bpy.data.objects.get(stroke)
                if source is None:
                    raise BakeError(f"the Grease Pencil object {stroke!r} of motion {name!r} is gone: it cannot be "
                                    "copied")
                copy = source.copy()
                copy.data = source.data.copy()
                copy.name = f"{source.name} ({new_name})"
                for collection in source.users_collection:
                    collection.objects.link(copy)
                made.append(copy)
                renamed[stroke] = copy.name
        summary = _bake(context, target, M.copied(motion, new_name, from_bone, to_bone, renamed))
    except BaseException:
        for copy in made:  # nothing half-made: the copied strokes go with a refused bake
            data = copy.data
            bpy.data.objects.remove(copy)
            if data.users == 0:
                compat.remove_grease_pencil_data(data)
        raise
    return summary


def remove_motion(arm, name):
    """Removes a stored motion (its keys stay: they are ordinary keys)."""
    store.read_motion(arm, name)
    store.remove(arm, name)  # (the overlay draws a motion only while it is stored: overlay.shown)


def set_settings(context, arm, name, bake=True, frames=None, range_mode=None, start=None, camera=None, **settings):
    """Changes a stored motion's settings (the panel's, by the same names), its frames (`frames`: a
    range of its own; or `range_mode`, and `start` for a motion as long as its drawing) and camera."""
    s_words = {k: v for k, v in settings.items() if v is not None}

    def change(motion):
        s = settings_from(**{**{k: v for k, v in motion.settings.__dict__.items() if v is not None}, **s_words})
        out = replace(motion, settings=s)
        if frames is not None:
            check_frames(*frames)
            out = replace(out, frames=tuple(frames), range="custom")
        elif range_mode is not None:
            if range_mode not in M.RANGES:
                raise BakeError(f"a motion's range must be one of {', '.join(M.RANGES)}, not {range_mode!r}")
            if range_mode == "custom" and out.frames is None:
                raise BakeError("a range of the motion's own needs its frames (--frames START:END)")
            out = replace(out, range=range_mode)
        if start is not None:
            out = replace(out, start=int(start))
        if camera is not None:
            if camera:
                _object(camera, 'CAMERA', "camera")
            out = replace(out, camera=camera, camera_found=True)
        return out
    return _edit(context, arm, name, change, bake)


def set_base(context, arm, name, stroke, gp_layer=None, frame=None, lines=None, bake=True):
    """Replaces a motion's base: a new space-time curve (the last stroke of `gp_layer` at `frame`;
    defaults: the active layer, the keyframe shown at the current frame) or key lines (lines="keys").
    The layers above it stay and apply on the new base."""
    gp = _object(stroke, 'GREASEPENCIL', "stroke")
    if gp_layer:
        lay = compat.find_layer(gp, gp_layer)
        if lay is None:
            raise BakeError(f"Grease Pencil object {gp.name!r} has no layer named {gp_layer!r}")
        frames = compat.stroke_frames(gp, lay)
        if frame is None:
            shown = [f for f in frames if f <= context.scene.frame_current]
            frame = shown[-1] if shown else (frames[0] if frames else None)
        if frame is None:
            raise BakeError(f"layer {lay.name!r} of {gp.name!r} has no stroke on any keyframe")
        layer_name = lay.name
    else:
        layer_name, shown = compat.active_layer(gp, context.scene.frame_current)
        frame = frame if frame is not None else shown

    def change(motion):
        base = replace(motion.base, stroke=gp.name, gp_layer=layer_name, frame=frame, stroke_found=True)
        out = replace(motion, layers=[base] + motion.layers[1:])
        if lines is not None:
            out = replace(out, settings=settings_from(**{**motion.settings.__dict__, "lines": lines}))
        return out
    return _edit(context, arm, name, change, bake)


def _layer_index(motion, layer_name):
    layer = motion.layer(layer_name)
    return motion.layers.index(layer)


def edit_layer(context, arm, name, layer_name, mute=None, rename=None, move=None, remove=False, bake=True):
    """One layer of a stored motion: mute or unmute it, rename it, move it (to a position 1.. above
    the base, or "up"/"down"), or remove it. The base stays first and cannot be muted or removed."""
    def change(motion):
        index = _layer_index(motion, layer_name)
        layers = list(motion.layers)
        layer = layers[index]
        is_base = index == 0
        if is_base and (mute or remove or move is not None):
            raise BakeError(f"layer {layer_name!r} is motion {name!r}'s base: it cannot be muted, moved or removed "
                            "(replace it with set-base)")
        if rename is not None:
            if not rename or rename in {x.name for x in layers if x is not layer}:
                raise BakeError(f"motion {name!r} already has a layer named {rename!r}" if rename
                                else "a layer needs a name")
            layer = layers[index] = replace(layer, name=rename)
        if mute is not None:
            layer = layers[index] = replace(layer, mute=mute)
        if remove:
            del layers[index]
        elif move is not None:
            target = {"up": index + 1, "down": index - 1}.get(move, move)
            if not isinstance(target, int) or not 1 <= target < len(layers):
                raise BakeError(f"layer {layer_name!r} cannot move to {move!r}: its place is 1 to {len(layers) - 1} "
                                "above the base")
            layers.insert(target, layers.pop(index))
        return replace(motion, layers=layers)
    return _edit(context, arm, name, change, bake)


def add_layer(context, arm, name, stroke=None, gp_layer="Over-sketch", layer_name=None, kind=M.OVERSKETCH):
    """A new over-sketch (or wave: kind) layer on top of a motion's stack, on Grease Pencil layer
    `gp_layer` of `stroke` (default: the base's object), made there when missing; a wave layer's
    wave is the stroke drawn there next (default settings: add_wave sets them). Returns the layer's name."""
    motion = store.read_motion(arm, name)
    gp = _object(stroke or motion.base.stroke, 'GREASEPENCIL', "stroke")
    if kind not in (M.OVERSKETCH, M.WAVE):
        raise BakeError(f"a layer added to a motion is an over-sketch or a wave layer, not {kind!r}")
    if _over_sketch_layer(motion, gp.name, gp_layer) is not None:
        raise BakeError(f"motion {name!r} already has an over-sketch layer on layer {gp_layer!r} of {gp.name!r}")
    new_name = M.unique_name(layer_name or gp_layer, {x.name for x in motion.layers})
    layer = M.Layer(name=new_name, kind=kind, stroke=gp.name, gp_layer=gp_layer,
                    wave=M.WaveSettings() if kind == M.WAVE else None)
    edited = replace(motion, layers=motion.layers + [layer])
    M.check_layers_apart(edited)
    compat.ensure_layer(gp, gp_layer)
    store.write(arm, M.as_stored(edited), index=store.names(arm).index(name))
    return new_name


def listing():
    """Every motion of the file, as plain data: [{armature, motion, ...}] (the command line's list)."""
    out = []
    for arm in store.armatures_with_motions():
        for m in store.read(arm):
            out.append(describe(arm, m))
    return out


def describe(arm, m):
    s = m.settings
    return {
        "armature": arm.name, "motion": m.name, "from": m.from_bone, "to": m.to_bone,
        "camera": m.camera or None, "range": m.range,
        **({"frames": list(m.frames)} if m.range == "custom" else {}),
        **({"start": m.start} if m.range in ("auto", "drawing") else {}),
        "settings": {"lines": s.lines, "behavior": s.behavior, "timing": s.timing, "stretch": s.stretch,
                     "max_stretch": s.max_stretch, "joints": s.joints, "bone_stretch": s.bone_stretch,
                     "inherit_stretch": s.inherit_stretch, "keys": s.keys, "tolerance": s.tolerance,
                     "key_span": s.key_span, "speed": s.speed, "loop": s.loop,
                     "allow_bones": list(s.allow_bones)},
        "layers": [{"name": layer.name, "kind": layer.kind, "stroke": layer.stroke, "gp_layer": layer.gp_layer,
                    "mute": layer.mute, **({"frame": layer.frame} if layer.kind == M.BASE else {}),
                    **({"keys": [{"frame": k.frame,
                                  "interval": "neighbours" if k.before is None else [k.frame - k.before,
                                                                                      k.frame + k.after],
                                  "time": k.time, "relative": k.relative} for k in layer.keys]}
                       if layer.kind == M.OVERSKETCH else {}),
                    **({"frame": layer.frame, "wave": _wave_listing(layer.wave)} if layer.kind == M.WAVE else {}),
                    **({"cans": [{"s": c.s, "frame": c.frame, "degrees": math.degrees(c.angle),
                                  **({"curve": c.u} if c.u is not None else {})} for c in layer.cans]}
                       if layer.kind == M.TWIST else {}),
                    **({"secondary": {"from": layer.secondary.from_bone, "to": layer.secondary.to_bone,
                                      "camera": layer.secondary.camera or None, "loop": layer.secondary.loop,
                                      "wins": layer.secondary.wins or None, "mirror": layer.secondary.mirror,
                                      "continues": layer.secondary.continues,
                                      "follow_body": layer.secondary.follow_body}}
                       if layer.kind == M.SECONDARY else {})}
                   for layer in m.layers],
    }


def camera_of(context, motion):
    return resolve_camera(context.scene, motion.camera, motion.camera_found)


def _wave_listing(w):
    return {"cycles": None if w.frames_per_cycle is not None else w.cycles, "frames_per_cycle": w.frames_per_cycle,
            "travel": w.travel, "amplitude": w.amplitude,
            "interval": None if w.start is None else [w.start, w.end], "ease": w.ease}
