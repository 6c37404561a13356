"""Benchmark, Blender side: an end-to-end bake against the floor of writing keys and Blender's Spline IK.

    blender -b --python-exit-code 1 -P tests/bench/blender_bake_bench.py -- [options]

  --repeats K   best of K runs of each method (default 5)
  --frames F    frames baked (default 250)     --bones B   bones in the chain (default 32)
  --points P    points of the stroke (default 300)         --camera ortho|persp (default ortho)

The extension must be installed and enabled for this Blender (BLENDER_USER_RESOURCES), as for the
Blender tests: `cmake --build build --target bench-blender` does that and runs this in 5.2 and 4.3.
Each method runs in its own Blender process (so its peak memory is its own); this process only
prints the figures and ratios from that one run. Nothing here fails on time: the machine is shared,
and timings are noisy, which is why each figure is the best of K.

Methods (every run starts from the same state: no action on the armature):
  floor        the same F-curves as the bake (B x (4 quaternion + 3 scale) + 3 root location, F keys
               each) created in a new action, then keyframe_points.add + foreach_set("co") alone;
               also with Spline IK's F-curve count (B x 10), and what each extra call costs.
  bake         a motion made once (operations.bake_new), then timed: operations.rebake(context, arm,
               name), which reads the stored motion and the stroke, solves and writes the keys; its
               time by phase, and a profile.
  sparse       the same for a motion with keys="sparse" and tolerance=SPARSE_TOLERANCE.
  oversketch   the same for a motion with its base and five over-sketched keys: an over-sketch Grease
               Pencil layer with five keyframes spread over the range, each a stroke drawn over the
               body at that frame (its line with a bump across it), registered with one
               operations.add_key; then timed: its re-bake (the five strokes and their camera
               matrices read, the keys found on their keyframes, the stack solved, keys written).
  live         a Live motion's re-bake as a finished stroke triggers it (Live Re-bake on the base's layer,
               the keys in place, the overlay's data made), against the 10 ms goal; its time by phase.
  paired       the ratios, from one process, interleaved (child_paired): among them a dense re-bake over
               its own keys (the frames the same) against the floor of such a re-bake: the same
               F-curves' keys rewritten in place with foreach_set("co") alone.
  splineik     what a user would do instead: a curve from the same stroke points, a short curve
               that travels along it (Curve modifier, its location animated), Spline IK on the tip
               bone (chain_count=B), then bpy.ops.nla.bake(visual_keying=True, bake_types={'POSE'}).
"""

import argparse
import cProfile
import io
import json
import os
import pstats
import resource
import subprocess
import sys
import time
import tracemalloc

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
os.environ.setdefault("STS_SOURCE_DIR", os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "blender"))
import blender_util as U  # noqa: E402

BONE_LENGTH = 0.25
SPARSE_TOLERANCE = 1e-3  # hook: the sparse bake's tolerance (fraction of the body line's length)
OVERSKETCH_KEYS = 5      # over-sketched keys of the oversketch motion
OVERSKETCH_LAYER = "Over"
PAIR_ROUNDS = 5          # the over-sketch and Live ratios: rounds of the two alone, per round of all nine


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="blender_bake_bench.py")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--frames", type=int, default=250)
    p.add_argument("--bones", type=int, default=32)
    p.add_argument("--points", type=int, default=300)
    p.add_argument("--camera", choices=("ortho", "persp"), default="ortho")
    p.add_argument("--child", choices=("floor", "floor_linear", "floor_splineik", "anatomy", "bake", "sparse",
                                       "oversketch", "splineik", "paired", "live"))
    args = p.parse_args(argv)
    args.repeats = max(1, args.repeats)
    return args


# --- The scene ---------------------------------------------------------------------------------

def stroke_points(n):
    """A pen stroke in the plane x = 0, left to right with two humps, 40 units across; the pen
    slows down and speeds up (delta_time in seconds since the first point)."""
    s = np.linspace(0.0, 1.0, n)
    points = np.column_stack([np.zeros(n), -20.0 + 40.0 * s, 3.0 * np.sin(2.0 * np.pi * s) + 1.5 * np.sin(5.0 * s)])
    step = 0.01 * (1.0 + 0.6 * np.sin(7.0 * s))
    return points, np.concatenate([[0.0], np.cumsum(step[1:])])


def build_scene(args):
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = 1, args.frames
    if args.camera == "ortho":
        camera = U.add_camera(orthographic=True, location=(60, 0, 0), ortho_scale=50.0)
    else:
        camera = U.add_camera(location=(60, 0, 0))
    heads = [(0.0, -20.0 + BONE_LENGTH * i, 0.0) for i in range(args.bones + 1)]
    arm = U.add_chain("Rig", heads)  # connected bones; the root b0 has no parent
    points, delta_time = stroke_points(args.points)
    gp = U.add_stroke("Stroke", points, delta_time)
    return scene, camera, arm, gp, points


def new_motion(args, scene, camera, arm, gp, name, **settings):
    """A stored motion of the rig along the stroke (b0 to the tip bone), made and baked once by
    operations.bake_new (as the command line's `bake`). Returns its summary."""
    operations = U.addon("operations")
    return operations.bake_new(bpy.context, gp.name, arm.name, "b0", f"b{args.bones - 1}", camera=camera.name,
                               frames=(1, args.frames), motion=name, replace_existing=True, **settings)


def rebake(arm, name):
    """The timed run: operations.rebake of a stored motion. Returns its summary."""
    return U.addon("operations").rebake(bpy.context, arm, name)


def oversketch_frames(frames):
    """OVERSKETCH_KEYS frames spread evenly over 1..frames (inside it)."""
    out = [int(round(1 + (frames - 1) * k / (OVERSKETCH_KEYS + 1))) for k in range(1, OVERSKETCH_KEYS + 1)]
    assert len(set(out)) == len(out), out
    return out


def key_stroke(arm, camera, joints_as, points=40):
    """A stroke drawn over the body: its joints at one frame (J x 3, armature space) resampled at
    `points` points by arc length, with a bump across the line (in the camera's view plane, a fifth of
    the line's length at its middle). World space."""
    m = np.array(arm.matrix_world, dtype=np.float64)
    joints = joints_as @ m[:3, :3].T + m[:3, 3]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(joints, axis=0), axis=1))])
    s = np.linspace(0.0, 1.0, points)
    line = np.column_stack([np.interp(s * arc[-1], arc, joints[:, k]) for k in range(3)])
    forward = -np.array(camera.matrix_world.normalized(), dtype=np.float64)[:3, 2]
    chord = line[-1] - line[0]
    across = np.cross(forward, chord)
    across /= np.linalg.norm(across)
    return line + (0.2 * arc[-1] * np.sin(np.pi * s))[:, None] * across


def add_oversketch(args, scene, camera, arm, gp, name):
    """Over-sketches motion `name` (baked, its base alone): a Grease Pencil layer OVERSKETCH_LAYER on
    the stroke's object with OVERSKETCH_KEYS keyframes, each holding a stroke drawn over the body at
    that frame, registered with operations.add_key once (which re-bakes). The base's layer stays
    active. Returns ({frame: key stroke points, world space}, the summary of add_key's bake)."""
    operations = U.addon("operations")
    base = rebake(arm, name)
    data = gp.data
    active = data.layers.active
    layer = data.layers.new(OVERSKETCH_LAYER)
    data.layers.active = active
    strokes = {}
    for frame in oversketch_frames(args.frames):
        points = key_stroke(arm, camera, base.joints_as[frame - 1]).astype(np.float32)
        drawing = layer.frames.new(frame).drawing
        drawing.add_strokes([len(points)])
        drawing.attributes["position"].data.foreach_set("vector", points.ravel())
        strokes[frame] = points.astype(np.float64)
    # One add_key makes the motion's over-sketch layer on that Grease Pencil layer, whose every
    # keyframe holding a stroke is a key: the five are keys from this bake on.
    summary = operations.add_key(bpy.context, arm, name, gp.name, OVERSKETCH_LAYER, min(strokes))
    return strokes, summary


def off_key_strokes(scene, camera, arm, chain, strokes):
    """For each over-sketched key, how far Blender's own evaluation of the baked rig at its frame
    lies from its stroke on screen: the largest distance of a joint to the stroke, over the stroke's
    length (both projected through the camera)."""
    out = {}
    for frame, points in strokes.items():
        joints = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, chain, frame))
        line = U.to_pixels(scene, camera, points)
        a, d = line[:-1], np.diff(line, axis=0)
        t = np.clip(np.einsum("jsk,sk->js", joints[:, None] - a, d) / np.einsum("sk,sk->s", d, d), 0.0, 1.0)
        off = np.linalg.norm(joints[:, None] - (a + t[..., None] * d), axis=2).min(axis=1)
        out[frame] = float(off.max() / np.linalg.norm(d, axis=1).sum())
    scene.frame_set(1)
    return out


def clear_action(obj):
    """Removes obj's action. (Unassigning it, anim.action = None, crashes Debian's 5.2.2 once a slot
    is assigned; removing the action does not.)"""
    anim = obj.animation_data
    if anim is not None and anim.action is not None:
        bpy.data.actions.remove(anim.action)


def count_keys(obj):
    return sum(len(k) for k in U.all_keys(obj).values())


# --- Measuring -----------------------------------------------------------------------------------

def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def maxrss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure(run, reset, repeats, count):
    """Best time of `repeats` runs, then one more under tracemalloc (Python allocations' peak).
    reset() puts the scene back and count() counts the keys written, both untimed."""
    reset()
    rss_before, maxrss_before = rss_mb(), maxrss_mb()
    times, keys = [], 0
    for _ in range(repeats):
        reset()
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
        keys = count()
    maxrss_after = maxrss_mb()
    reset()
    tracemalloc.start()
    run()
    py_peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return {"seconds": min(times), "median": float(np.median(times)), "keys": keys, "py_peak_mb": py_peak,
            "rss_before_mb": rss_before, "maxrss_growth_mb": max(0.0, maxrss_after - maxrss_before),
            "maxrss_mb": maxrss_after}


def profile_text(run, reset, lines=18):
    reset()
    prof = cProfile.Profile()
    prof.enable()
    run()
    prof.disable()
    out = io.StringIO()
    stats = pstats.Stats(prof, stream=out)
    stats.sort_stats("tottime").print_stats(lines)
    text = out.getvalue()
    return text[text.find("   ncalls"):].rstrip()


# --- Children: one method each -------------------------------------------------------------------

def bake_channels(bones):
    """(data_path, index, group) of the F-curves a bake writes: quaternion and scale of every bone,
    location of the root (the only unconnected bone)."""
    out = []
    for i in range(bones):
        name = f"b{i}"
        props = [("rotation_quaternion", 4), ("scale", 3)] + ([("location", 3)] if i == 0 else [])
        for prop, width in props:
            out += [(f'pose.bones["{name}"].{prop}', k, name) for k in range(width)]
    return out


def splineik_channels(bones):
    return [(f'pose.bones["b{i}"].{prop}', k, f"b{i}") for i in range(bones)
            for prop, width in (("location", 3), ("rotation_quaternion", 4), ("scale", 3)) for k in range(width)]


def child_floor(args, variant):
    """One floor variant: "floor" (add + co), "floor_linear" (+ interpolation LINEAR, what the dense
    bake and Blender's own bake write), "floor_splineik" (add + co on Spline IK's channels), or the
    call-by-call "anatomy"."""
    _, _, arm, _, _ = build_scene(args)
    frames = np.arange(1, args.frames + 1, dtype=np.float32)
    if variant == "anatomy":
        return {"anatomy": key_writing_anatomy(arm, bake_channels(args.bones), frames, args.repeats)}
    run = floor_run(args, arm, variant)
    return {variant: measure(run, lambda: clear_action(arm), args.repeats, lambda: count_keys(arm))}


def floor_run(args, arm, variant):
    """The floor's write, as a function: a new action, then each F-curve's keys with add + co
    (+ interpolation for "floor_linear")."""
    compat = U.addon("compat")
    frames = np.arange(1, args.frames + 1, dtype=np.float32)
    channels = splineik_channels(args.bones) if variant == "floor_splineik" else bake_channels(args.bones)
    rng = np.random.default_rng(1)
    co = [np.column_stack([frames, rng.random(len(frames))]).astype(np.float32).ravel() for _ in channels]
    linear = np.full(len(frames), bpy.types.Keyframe.bl_rna.properties["interpolation"]
                     .enum_items["LINEAR"].value, np.uint8) if variant == "floor_linear" else None

    def run():
        action, slot = compat.ensure_action(arm, "Floor")
        ch = compat.Channels(action, slot)
        for (path, index, group), values in zip(channels, co):
            points = ch.ensure(path, index, group).keyframe_points
            points.add(len(frames))
            points.foreach_set("co", values)
            if linear is not None:
                points.foreach_set("interpolation", linear)

    return run


def floor_in_place_run(args, arm, exact=False):
    """The floor of a re-bake over keys on the same frames, as a function: the bake's F-curves found
    in the armature's action (they hold F keys each), each rewritten in place with foreach_set("co")
    alone, what Blender needs at least to change the values. exact: cleared, added and written with
    co and interpolation LINEAR instead (the cheapest write that leaves every key as a fresh one's,
    keys.py: what the re-bake does)."""
    compat = U.addon("compat")
    frames = np.arange(1, args.frames + 1, dtype=np.float32)
    channels = bake_channels(args.bones)
    rng = np.random.default_rng(2)
    co = [np.column_stack([frames, rng.random(len(frames))]).astype(np.float32).ravel() for _ in channels]
    linear = np.full(len(frames), bpy.types.Keyframe.bl_rna.properties["interpolation"]
                     .enum_items["LINEAR"].value, np.uint8)

    def run():
        anim = arm.animation_data
        ch = compat.Channels(anim.action, anim.action_slot if compat.SLOTTED else None)
        for (path, index, group), values in zip(channels, co):
            points = ch.ensure(path, index, group).keyframe_points
            assert len(points) == len(frames)
            if exact:
                points.clear()
                points.add(len(frames))
            points.foreach_set("co", values)
            if exact:
                points.foreach_set("interpolation", linear)

    return run


def key_writing_anatomy(arm, channels, frames, repeats):
    """What each call of a dense write costs, summed over all F-curves (best of `repeats`)."""
    compat = U.addon("compat")
    linear = np.full(len(frames), bpy.types.Keyframe.bl_rna.properties["interpolation"]
                     .enum_items["LINEAR"].value, np.uint8)
    linear32 = linear.astype(np.int32)
    co32 = np.column_stack([frames, frames * 0.5]).astype(np.float32).ravel()
    co64 = co32.astype(np.float64)
    selected = np.ones(len(frames), bool)
    zeros = np.zeros(2 * len(frames), np.float32)

    def every_property(p):  # (what an in-place rewrite as exact as clear + add would write)
        p.foreach_set("co", co32)
        p.foreach_set("handle_left", zeros)
        p.foreach_set("handle_right", zeros)
        for prop in ("interpolation", "handle_left_type", "handle_right_type", "easing", "type"):
            p.foreach_set(prop, linear)
        for prop in ("back", "amplitude", "period"):
            p.foreach_set(prop, zeros[:len(frames)])
        for prop in ("select_control_point", "select_left_handle", "select_right_handle"):
            p.foreach_set(prop, selected)
    steps = {
        "fcurves.new + group": None,
        "keyframe_points.add": lambda p, fc: p.add(len(frames)),
        "foreach_set co (float32)": lambda p, fc: p.foreach_set("co", co32),
        "foreach_set co (float64: converted)": lambda p, fc: p.foreach_set("co", co64),
        "foreach_set interpolation (uint8)": lambda p, fc: p.foreach_set("interpolation", linear),
        "foreach_set interpolation (int32: item by item)": lambda p, fc: p.foreach_set("interpolation", linear32),
        "foreach_set handle_left": lambda p, fc: p.foreach_set("handle_left", co32),
        "foreach_set handle_left_type (uint8)": lambda p, fc: p.foreach_set("handle_left_type", linear),
        "foreach_get co (float32)": lambda p, fc: p.foreach_get("co", co32),
        "foreach_get interpolation (uint8)": lambda p, fc: p.foreach_get("interpolation", linear),
        "foreach_set back (float32)": lambda p, fc: p.foreach_set("back", frames),
        "foreach_set select_control_point (bool)": lambda p, fc: p.foreach_set("select_control_point", selected),
        "FCurve.range()": lambda p, fc: fc.range(),
        "in place, every property a fresh key has": lambda p, fc: every_property(p),
        "clear + add + co + interpolation (keys.py)": lambda p, fc: (p.clear(), p.add(len(frames)),
                                                                     p.foreach_set("co", co32),
                                                                     p.foreach_set("interpolation", linear)),
        "fc.update()": lambda p, fc: fc.update(),
        "keyframe_points.clear": lambda p, fc: p.clear(),
    }
    best = {name: float("inf") for name in steps}
    for _ in range(repeats):
        clear_action(arm)
        start = time.perf_counter()
        action, slot = compat.ensure_action(arm, "Anatomy")
        ch = compat.Channels(action, slot)
        fcs = [ch.ensure(path, index, group) for path, index, group in channels]
        best["fcurves.new + group"] = min(best["fcurves.new + group"], time.perf_counter() - start)
        pairs = [(fc.keyframe_points, fc) for fc in fcs]
        for name, step in steps.items():
            if step is None:
                continue
            start = time.perf_counter()
            for p, fc in pairs:
                step(p, fc)
            best[name] = min(best[name], time.perf_counter() - start)
    clear_action(arm)
    return best


def child_bake(args, kind="dense"):
    """A stored motion (its base alone: "dense" or "sparse"; or "oversketch": with five over-sketched
    keys) re-baked: timed, by phase, profiled."""
    scene, camera, arm, gp, _ = build_scene(args)
    extra = {"keys": "sparse", "tolerance": SPARSE_TOLERANCE} if kind == "sparse" else {}
    new_motion(args, scene, camera, arm, gp, kind, **extra)
    result = {}
    if kind == "oversketch":
        strokes, summary = add_oversketch(args, scene, camera, arm, gp, kind)
        result["sketched_keys"] = len(summary.sketched_keys)
    state = {}

    def run():
        state["summary"] = rebake(arm, kind)

    def reset():
        clear_action(arm)

    result["bake"] = measure(run, reset, args.repeats, lambda: state["summary"].keys)
    result["bake"]["keys_in_action"] = count_keys(arm)
    result["summary"] = state["summary"].line()
    if kind == "oversketch":
        # Blender's evaluation of the re-baked rig lies on each key's stroke at its frame; with the
        # base alone it does not (the keys changed the motion there).
        chain = [f"b{i}" for i in range(args.bones)]
        result["off_keys"] = off_key_strokes(scene, camera, arm, chain, strokes)
        operations = U.addon("operations")
        operations.edit_layer(bpy.context, arm, kind, OVERSKETCH_LAYER, mute=True)  # re-baked muted
        result["off_keys_muted"] = off_key_strokes(scene, camera, arm, chain, strokes)
        operations.edit_layer(bpy.context, arm, kind, OVERSKETCH_LAYER, mute=False, bake=False)
    result["phases"] = phases(run, reset, args.repeats)
    result["profile"] = profile_text(run, reset)
    return result


def child_live(args):
    """A Live motion re-baked the way a finished stroke re-bakes it (issue 14 point 7: at most 16 ms
    for 32 bones and 250 frames; issue 20 point 9: 10 ms): Live Re-bake, the Draw (Live) macro's second step, on the base's
    layer, the keys already there (what an animator's next stroke replaces); the overlay's data for
    the motion made too (overlay.remember, part of every bake)."""
    scene, camera, arm, gp, _ = build_scene(args)
    new_motion(args, scene, camera, arm, gp, "live")
    arm.spacetime_sketch.motions["live"].live = True
    bpy.context.view_layer.objects.active = gp
    gp.data.layers.active = gp.data.layers["Lines"]
    overlay, live = U.addon("overlay"), U.addon("live")

    def run():  # (what Live Re-bake does: the stroke's own undo step is Blender's, pushed anyway)
        assert live.rebake_live(bpy.context, gp.name, "Lines", print) == [(arm.name, "live")]

    def run_operator():  # (the operator alone also pushes an undo step, which the macro does once)
        assert bpy.ops.spacetime_sketch.live_bake() == {'FINISHED'}

    # (the keys counted after each timed run, as measure() does, not in it)
    result = {"live": measure(run, lambda: None, args.repeats, lambda: count_keys(arm)),
              "live_operator": measure(run_operator, lambda: None, args.repeats, lambda: count_keys(arm))}
    result["phases"] = phases(run, lambda: None, args.repeats)
    shown = overlay.shown(arm.name, "live")
    result["overlay_frames"] = len(shown.line_ws) if shown is not None else 0
    result.update(idle_playback(scene, args))
    return result


def idle_playback(scene, args):
    """An idle scene with live motions (issue 14 point 7: it costs nothing per frame change): every
    frame of the scene once, with the add-on's app handlers in place (each counting its calls), then
    with them all taken out, interleaved."""
    package = U.addon().__name__
    lists = [getattr(bpy.app.handlers, name) for name in dir(bpy.app.handlers)
             if isinstance(getattr(bpy.app.handlers, name), list)]
    ours = [(handlers, h) for handlers in lists for h in list(handlers) if getattr(h, "__module__", "").startswith(package)]
    calls = {"n": 0}

    def counting(h):
        def wrapped(*a):
            calls["n"] += 1
            return h(*a)
        return bpy.app.handlers.persistent(wrapped)

    def playback():
        for frame in range(scene.frame_start, scene.frame_end + 1):
            scene.frame_set(frame)

    def timed():
        start = time.perf_counter()
        playback()
        return time.perf_counter() - start

    wrapped = [(handlers, h, counting(h)) for handlers, h in ours]
    with_ours, without = [], []
    try:
        for handlers, h, w in wrapped:
            handlers[handlers.index(h)] = w
        for _ in range(max(3, args.repeats)):
            with_ours.append(timed())
            for handlers, _, w in wrapped:
                handlers.remove(w)
            without.append(timed())
            for handlers, _, w in wrapped:
                handlers.append(w)
    finally:
        for handlers, h, w in wrapped:
            if w in handlers:
                handlers[handlers.index(w)] = h
    return {"idle_with": min(with_ours), "idle_without": min(without), "idle_calls": calls["n"],
            "idle_handlers": len(ours), "idle_frames": scene.frame_end - scene.frame_start + 1}


def phases(run, reset, repeats):
    """Best time of each phase of a bake, by wrapping the functions it calls (where they exist)."""
    import spacetime_sketch_native as native
    compat, commit, gather, store, overlay, watch = (U.addon(m) for m in ("compat", "commit", "gather", "store",
                                                                          "overlay", "watch"))
    operations, motion, rig_safety = (U.addon(m) for m in ("operations", "motion", "rig_safety"))
    targets = [("read the stored motions (store.read)", store, "read"),
               ("gather: the scene into arrays", operations, "gather"),
               ("  of which the strokes (compat.read_keyframe_stroke)", compat, "read_keyframe_stroke"),
               ("  of which the keyframes (compat.stroke_frames)", compat, "stroke_frames"),
               ("  of which camera and armature matrices (world_matrices)", gather, "world_matrices"),
               ("  of which the keys of a layer (motion.keys_of_layer)", motion, "keys_of_layer"),
               ("  of which the rig's safety check", rig_safety, "check_untouched"),
               ("core: read the input, start the solve", native, "bake"),
               ("make F-curves and keys (ChainKeys, during the solve)", commit.ChainKeys, "_make"),
               ("wait for the rest of the solve", native.PendingBake, "result"),
               ("write the values (ChainKeys.write)", commit.ChainKeys, "write"),
               ("  of which LinearKeys.write", U.addon("keys").LinearKeys, "write"),
               ("store the motion (store.write)", store, "write"),
               ("the fingerprint of its strokes (watch.stamp)", watch, "stamp"),
               ("the overlay's data (overlay.remember)", overlay, "remember"),
               ("the secondary lines' step (operations._bake_secondaries)", operations, "_bake_secondaries")]
    spent = {}
    originals = []
    for label, module, name in targets:
        original = getattr(module, name, None)
        if original is None:
            continue

        def wrapped(*a, _original=original, _label=label, **k):
            start = time.perf_counter()
            try:
                return _original(*a, **k)
            finally:
                spent[_label] = spent.get(_label, 0.0) + time.perf_counter() - start
        originals.append((module, name, original))
        setattr(module, name, wrapped)
    best = {}
    order = [label for label, _, _ in targets]
    try:
        for _ in range(repeats):
            reset()
            spent.clear()
            start = time.perf_counter()
            run()
            total = time.perf_counter() - start
            if not best or total < best["total"]:
                best = dict(spent, total=total)
    finally:
        for module, name, original in originals:
            setattr(module, name, original)
    accounted = sum(v for k, v in best.items() if k != "total" and not k.startswith("  "))
    out = {label: best.get(label, 0.0) for label in order}  # (0: not called in this bake)
    out["other (checks, settings, the summary)"] = best["total"] - accounted
    out["total"] = best["total"]
    return out


def child_paired(args):
    """The timings the ratios are made of, from one process and interleaved: each round runs the
    floor, the dense bake, the floor with interpolation and the sparse bakes one after the other, so
    that the machine's load, which drifts on a shared machine, weighs on all of them alike. Best
    of the rounds. The bakes are re-bakes of stored motions (operations.rebake): the base alone
    (dense; sparse at two tolerances) and the base with five over-sketched keys (dense).
    A re-bake over its own keys ("rebake_own", Live's case) runs on the dense bake's keys, beside its
    floor on the same keys (floor_in_place_run: foreach_set("co") in place; "floor_exact": cleared,
    added and written, as the re-bake does).
    The over-sketch ratio compares two bakes that differ by a few percent, less than the noise of
    a loaded machine at best of K: it is read from PAIR_ROUNDS x K more rounds of those two alone,
    one after the other ("pair_base", "pair_oversketch")."""
    scene, camera, arm, gp, _ = build_scene(args)
    new_motion(args, scene, camera, arm, gp, "dense")
    new_motion(args, scene, camera, arm, gp, "sparse", keys="sparse", tolerance=SPARSE_TOLERANCE)
    new_motion(args, scene, camera, arm, gp, "sparse_default", keys="sparse")  # the add-on's own tolerance
    new_motion(args, scene, camera, arm, gp, "oversketch")
    add_oversketch(args, scene, camera, arm, gp, "oversketch")
    runs = {"floor": floor_run(args, arm, "floor"), "floor_linear": floor_run(args, arm, "floor_linear"),
            "bake": lambda: rebake(arm, "dense"),
            # (these three on the keys the dense bake just wrote: the same F-curves, the same frames)
            "rebake_own": lambda: rebake(arm, "dense"), "floor_in_place": floor_in_place_run(args, arm),
            "floor_exact": floor_in_place_run(args, arm, exact=True),
            "oversketch": lambda: rebake(arm, "oversketch"),
            "sparse": lambda: rebake(arm, "sparse"), "sparse_default": lambda: rebake(arm, "sparse_default")}
    on_keys = ("rebake_own", "floor_in_place", "floor_exact")
    times = {name: [] for name in runs}
    for _ in range(args.repeats):
        for name, run in runs.items():
            if name not in on_keys:
                clear_action(arm)
            else:  # (as between two strokes in Live: the scene evaluated with the keys there, untimed)
                bpy.context.view_layer.update()
            start = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - start)
    pair = {"pair_base": runs["bake"], "pair_oversketch": runs["oversketch"]}
    times.update({name: [] for name in pair})
    for _ in range(PAIR_ROUNDS * args.repeats):
        for name, run in pair.items():
            clear_action(arm)
            start = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - start)
    # Live's ratio, the same way: the re-bake over its own keys and its floor, alone, one after the
    # other, on the dense bake's keys (the scene evaluated before each, untimed).
    rebake(arm, "dense")
    own = {"pair_own": runs["rebake_own"], "pair_in_place": runs["floor_in_place"]}
    times.update({name: [] for name in own})
    for _ in range(PAIR_ROUNDS * args.repeats):
        for name, run in own.items():
            bpy.context.view_layer.update()
            start = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - start)
    clear_action(arm)
    return {name: {"seconds": min(t), "median": float(np.median(t))} for name, t in times.items()}


def child_splineik(args):
    scene, camera, arm, gp, points = build_scene(args)
    # The stroke as a curve object (a poly spline through the same points).
    path_data = bpy.data.curves.new("StrokePath", 'CURVE')
    path_data.dimensions = '3D'
    spline = path_data.splines.new('POLY')
    spline.points.add(len(points) - 1)
    spline.points.foreach_set("co", np.column_stack([points, np.ones(len(points))]).astype(np.float32).ravel())
    path = bpy.data.objects.new("StrokePath", path_data)
    scene.collection.objects.link(path)
    # The body: a poly curve whose points are hooked to empties that follow the stroke (Follow Path,
    # fixed positions, their offsets animated linearly), so the curve is the stretch of the stroke
    # the body covers at each frame and travels from the stroke's start to its end.
    body_length = BONE_LENGTH * args.bones
    stroke_length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
    body_share = body_length / stroke_length
    count = min(args.bones, 8) + 1
    body_data = bpy.data.curves.new("Body", 'CURVE')
    body_data.dimensions = '3D'
    body_spline = body_data.splines.new('POLY')
    body_spline.points.add(count - 1)  # all at the origin: each hook puts its point at its empty
    body = bpy.data.objects.new("Body", body_data)
    scene.collection.objects.link(body)
    for j in range(count):
        empty = bpy.data.objects.new(f"Along.{j}", None)
        scene.collection.objects.link(empty)
        follow = empty.constraints.new('FOLLOW_PATH')
        follow.target, follow.use_fixed_location = path, True
        for frame, start in ((1, 0.0), (args.frames, 1.0 - body_share)):
            follow.offset_factor = start + body_share * j / (count - 1)
            follow.keyframe_insert("offset_factor", frame=frame)
        set_linear(empty)
        hook = body.modifiers.new(f"Hook.{j}", 'HOOK')
        hook.object = empty
        hook.vertex_indices_set([j])
    tip = arm.pose.bones[f"b{args.bones - 1}"]
    constraint = tip.constraints.new('SPLINE_IK')
    constraint.target, constraint.chain_count = body, args.bones
    for bone in arm.pose.bones:
        bone.rotation_mode = 'QUATERNION'
    bpy.context.view_layer.objects.active = arm
    arm.select_set(True)
    bpy.ops.object.mode_set(mode='POSE')
    travel, off_stroke = travel_check(scene, arm, points, args.frames, args.bones)

    def run():
        assert bpy.ops.nla.bake(frame_start=1, frame_end=args.frames, only_selected=False, visual_keying=True,
                                bake_types={'POSE'}) == {'FINISHED'}

    def reset():
        clear_action(arm)
        scene.frame_set(1)

    result = {"splineik": measure(run, reset, args.repeats, lambda: count_keys(arm)), "root_travel": travel,
              "off_stroke": off_stroke}
    result["profile"] = profile_text(run, reset, lines=12)
    return result


def set_linear(obj):
    anim = obj.animation_data
    if bpy.app.version >= (4, 4, 0):
        from bpy_extras import anim_utils
        fcurves = anim_utils.action_get_channelbag_for_slot(anim.action, anim.action_slot).fcurves
    else:
        fcurves = anim.action.fcurves
    for fc in fcurves:
        for key in fc.keyframe_points:
            key.interpolation = 'LINEAR'


def travel_check(scene, arm, points, frames, bones):
    """(how far the chain's root moves from the first frame to the last, the farthest any joint is
    from the stroke at the middle frame), in world units: a check that the Spline IK setup follows
    the stroke."""
    def joints(frame):
        scene.frame_set(frame)
        pose = [arm.pose.bones[f"b{i}"] for i in range(bones)]
        return np.array([arm.matrix_world @ b.head for b in pose] + [arm.matrix_world @ pose[-1].tail])
    first, middle, last = joints(1), joints((1 + frames) // 2), joints(frames)
    scene.frame_set(1)
    a, d = points[:-1], np.diff(points, axis=0)
    t = np.clip(np.einsum("jsk,sk->js", middle[:, None] - a, d) / np.einsum("sk,sk->s", d, d), 0.0, 1.0)
    off = np.linalg.norm(middle[:, None] - (a + t[..., None] * d), axis=2).min(axis=1)
    return float(np.linalg.norm(last[0] - first[0])), float(off.max())


CHILDREN = {"floor": lambda a: child_floor(a, "floor"), "floor_linear": lambda a: child_floor(a, "floor_linear"),
            "floor_splineik": lambda a: child_floor(a, "floor_splineik"),
            "anatomy": lambda a: child_floor(a, "anatomy"), "bake": child_bake,
            "sparse": lambda a: child_bake(a, "sparse"), "oversketch": lambda a: child_bake(a, "oversketch"),
            "splineik": child_splineik, "paired": child_paired, "live": child_live}


# --- The parent: run every method in its own Blender, print the figures ---------------------------

def run_child(method, argv):
    command = [bpy.app.binary_path, "-b", "--python-exit-code", "1", "-P", os.path.abspath(__file__), "--",
               *argv, "--child", method]
    done = subprocess.run(command, capture_output=True, text=True)
    for line in done.stdout.splitlines():
        if line.startswith("BENCH_JSON "):
            return json.loads(line[len("BENCH_JSON "):])
    sys.stderr.write(done.stdout[-4000:] + done.stderr[-4000:])
    raise SystemExit(f"blender_bake_bench: the {method} run failed (exit {done.returncode})")


def mb(x):
    return f"{x:7.1f}"


def loadavg():
    """The machine's load average (1, 5, 15 minutes), as /proc/loadavg says: absolute times on a
    shared machine are read beside it."""
    try:
        with open("/proc/loadavg") as f:
            return " ".join(f.read().split()[:3])
    except OSError:
        return "unknown"


def report(args, results):
    floor = results["floor"]["floor"]
    print(f"\n{bpy.app.version_string}: {args.bones}-bone chain, {args.frames} frames, "
          f"{args.points}-point stroke, {args.camera} camera; best of {args.repeats}, each method in its own "
          f"Blender process; load average {results['load_before']} before, {loadavg()} after")
    print(f"{'method':46s} {'seconds':>9s} {'median':>8s} {'keys':>7s} {'us/key':>7s} {'x floor':>8s} "
          f"{'py peak MB':>10s} {'maxRSS +MB':>10s}")

    def row(label, r, reference):
        per_key = 1e6 * r["seconds"] / r["keys"] if r["keys"] else float("nan")
        print(f"{label:46s} {r['seconds']:9.4f} {r['median']:8.4f} {r['keys']:7d} {per_key:7.3f} "
              f"{r['seconds'] / reference:8.2f} "
              f"{mb(r['py_peak_mb']):>10s} {mb(r['maxrss_growth_mb']):>10s}")

    row("(a) floor: add + foreach_set co", floor, floor["seconds"])
    row("    floor + foreach_set interpolation LINEAR", results["floor"]["floor_linear"], floor["seconds"])
    bake = results["bake"]
    row("re-bake, dense (read, solve, write keys)", bake["bake"], floor["seconds"])
    row(f"bake, sparse (tolerance {SPARSE_TOLERANCE:g})", results["sparse"]["bake"], floor["seconds"])
    over = results["oversketch"]
    row(f"bake, dense, {OVERSKETCH_KEYS} over-sketched keys", over["bake"], floor["seconds"])
    floor_b = results["floor"]["floor_splineik"]
    row("(a') floor with Spline IK's channels", floor_b, floor_b["seconds"])
    spline = results["splineik"]
    row("(b) Spline IK + nla.bake (visual keying)", spline["splineik"], floor_b["seconds"])
    paired = results["paired"]
    default_tolerance = U.addon("motion").Settings().tolerance
    print(f"\ninterleaved in one process (each round runs all nine in turn; best of {args.repeats} rounds, "
          "the figures the goals are read from; the bakes are re-bakes of stored motions):")
    for name, label in (("floor", "(a) floor: add + foreach_set co"), ("floor_linear", "    floor + interpolation LINEAR"),
                        ("bake", "bake, dense (the base alone)"),
                        ("rebake_own", "re-bake, dense, over its own keys"),
                        ("floor_in_place", "(c) floor in place: foreach_set co alone"),
                        ("floor_exact", "    clear + add + co + interpolation"),
                        ("oversketch", f"bake, dense, base + {OVERSKETCH_KEYS} over-sketched keys"),
                        ("sparse", f"bake, sparse (tolerance {SPARSE_TOLERANCE:g})"),
                        ("sparse_default", f"bake, sparse (default tolerance {default_tolerance:g})")):
        print(f"  {label:44s} {paired[name]['seconds']:9.4f} {paired[name]['median']:8.4f} "
              f"{paired[name]['seconds'] / paired['floor']['seconds']:8.2f}x floor")
    print(f"goal: dense bake within 1.5x of the floor: {paired['bake']['seconds'] / paired['floor']['seconds']:.2f}x "
          f"(interleaved); sparse / dense: {paired['sparse']['seconds'] / paired['bake']['seconds']:.2f}x at tolerance "
          f"{SPARSE_TOLERANCE:g}, {paired['sparse_default']['seconds'] / paired['bake']['seconds']:.2f}x at the "
          f"default {default_tolerance:g} (faster when below 1)")
    own, in_place, exact = paired["rebake_own"], paired["floor_in_place"], paired["floor_exact"]
    pair_own, pair_in_place = paired["pair_own"], paired["pair_in_place"]
    print(f"goal: a dense re-bake over its own keys (the same frames: Live's re-bake) at most 1.3x its floor (c), "
          f"medians: {pair_own['median'] / pair_in_place['median']:.2f}x ({1e3 * pair_own['median']:.1f} ms and "
          f"{1e3 * pair_in_place['median']:.1f} ms, {PAIR_ROUNDS * args.repeats} rounds of the two alone, interleaved; "
          f"best {pair_own['seconds'] / pair_in_place['seconds']:.2f}x; in the rounds of all nine "
          f"{own['median'] / in_place['median']:.2f}x); its keys' writing alone (clear + add + co + interpolation) "
          f"{exact['median'] / in_place['median']:.2f}x (c); over no keys, against (a): "
          f"{paired['bake']['median'] / paired['floor']['median']:.2f}x medians")
    pair_base, pair_over = paired["pair_base"], paired["pair_oversketch"]
    print(f"goal: re-baking with {OVERSKETCH_KEYS} over-sketched keys at most 1.3x the base alone: "
          f"{pair_over['seconds'] / pair_base['seconds']:.2f}x ({pair_base['seconds']:.4f} s and "
          f"{pair_over['seconds']:.4f} s, best of {PAIR_ROUNDS * args.repeats} rounds of the two alone, interleaved; "
          f"medians {pair_over['median'] / pair_base['median']:.2f}x; "
          f"in the rounds of all nine: {paired['oversketch']['seconds'] / paired['bake']['seconds']:.2f}x)")
    live, live_op = results["live"]["live"], results["live"]["live_operator"]
    print(f"goal: a Live re-bake ({args.bones} bones, {args.frames} frames: Live Re-bake's work, keys in place, the "
          f"overlay's data made) within 10 ms: median {1e3 * live['median']:.1f} ms (best {1e3 * live['seconds']:.1f} "
          f"ms, {live['median'] / 0.010:.2f}x the goal); called as an operator of its own, with its undo step: "
          f"median {1e3 * live_op['median']:.1f} ms (best {1e3 * live_op['seconds']:.1f} ms)")
    idle = results["live"]
    print(f"goal: an idle scene with a live motion costs nothing per frame change: playing its {idle['idle_frames']} "
          f"frames took {1e3 * idle['idle_with']:.1f} ms with the add-on's {idle['idle_handlers']} app handlers, "
          f"{1e3 * idle['idle_without']:.1f} ms without them ({idle['idle_with'] / idle['idle_without']:.2f}x); "
          f"the add-on's handlers ran {idle['idle_calls']} times during playback")
    print(f"separate processes: dense bake {bake['bake']['seconds'] / floor['seconds']:.2f}x the floor; "
          f"dense bake / Spline IK bake: {bake['bake']['seconds'] / spline['splineik']['seconds']:.2f}x in time, "
          f"{(bake['bake']['seconds'] / bake['bake']['keys']) / (spline['splineik']['seconds'] / spline['splineik']['keys']):.2f}x per key")
    print(f"(Spline IK check: the chain's root travels {spline['root_travel']:.2f} units over the shot, its joints "
          f"are within {spline['off_stroke']:.3f} of the stroke at the middle frame; "
          f"keys in the bake's action {bake['bake']['keys_in_action']}, reported {bake['bake']['keys']})")
    print(f"memory: py peak = tracemalloc peak of one run (Python and numpy allocations); maxRSS +MB = growth of "
          f"the process's peak RSS over the timed runs (processes start at {results['bake']['bake']['maxrss_mb'] - results['bake']['bake']['maxrss_growth_mb']:.0f} MB)")
    print("\nwhere a re-bake's time goes (best run, seconds, share of the bake; the solve runs on another "
          "thread while the F-curves are made):")
    base_phases, over_phases, live_phases = bake["phases"], over["phases"], results["live"]["phases"]
    print(f"  {'':60s} {'base alone':>17s} {f'+ {OVERSKETCH_KEYS} keys':>17s}")
    for label in over_phases:
        if label == "total":
            continue
        cells = []
        for ph in (base_phases, over_phases):
            seconds = ph.get(label, 0.0)
            cells.append(f"{seconds:9.4f} {100 * seconds / ph['total']:5.1f}%")
        print(f"  {label:60s} {cells[0]:>17s} {cells[1]:>17s}")
    print(f"  {'total':60s} {base_phases['total']:9.4f}{'':8s} {over_phases['total']:9.4f}")
    print("\nwhere a Live re-bake's time goes (best run, seconds; the keys already on the same frames):")
    for label, seconds in live_phases.items():
        if seconds or label == "total":
            print(f"  {label:60s} {seconds:9.4f} {100 * seconds / live_phases['total']:5.1f}%")
    print("\nkey writing, call by call, summed over the bake's F-curves (best of the repeats, seconds):")
    for label, seconds in results["floor"]["anatomy"].items():
        print(f"  {label:40s} {seconds:9.4f}")
    print("\nprofiles (cProfile, by own time; Blender's RNA functions such as keyframe_points.add/clear and "
          "fc.update() are not listed: their time counts in their caller's own time)")
    print(f"\nprofile of one dense re-bake (the base alone):\n{bake['profile']}")
    print(f"\nprofile of one dense re-bake with {OVERSKETCH_KEYS} over-sketched keys:\n{over['profile']}")
    print(f"\nprofile of one Spline IK nla.bake:\n{spline['profile']}")
    print(f"\nlast bake: {bake['summary']}")
    print(f"last over-sketched bake: {over['summary']}")
    print("over-sketched keys: Blender's evaluated joints off each key's stroke at its frame (over the stroke's "
          "length): " + ", ".join(f"frame {f}: {d:.1e}" for f, d in over["off_keys"].items())
          + "; with the layer muted: " + ", ".join(f"{d:.2f}" for d in over["off_keys_muted"].values()))


def check(args, results):
    """What must hold whatever the timings: every method wrote the keys it should, and the Spline IK
    chain really follows the stroke. Returns the problems found."""
    problems = []
    dense = (args.bones * 7 + 3) * args.frames
    bake = results["bake"]["bake"]
    if not bake["keys"] == bake["keys_in_action"] == dense:
        problems.append(f"the bake reported {bake['keys']} keys, its action has {bake['keys_in_action']}, "
                        f"expected {dense}")
    over = results["oversketch"]
    if not over["bake"]["keys"] == over["bake"]["keys_in_action"] == dense:
        problems.append(f"the over-sketched bake reported {over['bake']['keys']} keys, its action has "
                        f"{over['bake']['keys_in_action']}, expected {dense}")
    if over["sketched_keys"] != OVERSKETCH_KEYS:
        problems.append(f"the over-sketched bake used {over['sketched_keys']} keys, expected {OVERSKETCH_KEYS}")
    if max(over["off_keys"].values()) > 1e-3:
        problems.append(f"the over-sketched bake's joints are off their keys' strokes: {over['off_keys']}")
    if min(over["off_keys_muted"].values()) < 0.02:
        problems.append(f"muting the over-sketch layer left the joints on the keys' strokes: {over['off_keys_muted']}")
    for name, want in (("floor", dense), ("floor_linear", dense), ("floor_splineik", args.bones * 10 * args.frames)):
        if results["floor"][name]["keys"] != want:
            problems.append(f"{name} wrote {results['floor'][name]['keys']} keys, expected {want}")
    spline = results["splineik"]
    if spline["splineik"]["keys"] != args.bones * 10 * args.frames:
        problems.append(f"the Spline IK bake wrote {spline['splineik']['keys']} keys, expected {args.bones * 10 * args.frames}")
    if spline["off_stroke"] > 0.05 * BONE_LENGTH * args.bones or spline["root_travel"] < BONE_LENGTH:
        problems.append(f"the Spline IK chain does not follow the stroke (travels {spline['root_travel']:.3f}, "
                        f"{spline['off_stroke']:.3f} off it)")
    return problems


def main():
    args = parse_args()
    if args.child:
        print("BENCH_JSON " + json.dumps(CHILDREN[args.child](args)), flush=True)
        return
    argv = [f"--repeats={args.repeats}", f"--frames={args.frames}", f"--bones={args.bones}",
            f"--points={args.points}", f"--camera={args.camera}"]
    results = {"floor": {}, "load_before": loadavg()}
    for method in ("floor", "floor_linear", "floor_splineik", "anatomy"):
        results["floor"].update(run_child(method, argv))
    for method in ("bake", "sparse", "oversketch", "splineik", "paired", "live"):
        results[method] = run_child(method, argv)
    report(args, results)
    problems = check(args, results)
    if problems:
        raise SystemExit("blender_bake_bench: " + "; ".join(problems))


main()
