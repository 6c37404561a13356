"""Benchmark, Blender side (issue 12, point 6): a bake of the spine of the rig Rigify generates from
its Basic Human metarig, against the same bake on the metarig's own spine, side by side in one run.

    blender -b --python-exit-code 1 -P tests/bench/rigify_spine_bench.py -- [--repeats K] [--frames F]

The extension must be installed and enabled for this Blender (BLENDER_USER_RESOURCES), as for the
Blender tests (`cmake --build build --target bench-blender` does that). The same stroke (a recorded
pen arc fitted across the spine, seen from the side by a perspective camera) is baked over F frames
(default 250) onto `DEF-spine`..`DEF-spine.003` of the generated rig (keyed on torso and the
spine_fk controls) and onto `spine`..`spine.003` of the metarig; each is timed as
operations.rebake (read the stored motion, solve, write the keys), best of K (default 5). Prints
both times and their ratio (the goal is at most 10x). Nothing fails on time: the machine is shared.
"""

import argparse
import os
import sys
import time

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
os.environ.setdefault("STS_SOURCE_DIR", os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "blender"))
import blender_util as U  # noqa: E402
import rig_util as R  # noqa: E402

GOAL = 10.0


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="rigify_spine_bench.py")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--frames", type=int, default=250)
    args = p.parse_args(argv)
    args.repeats = max(1, args.repeats)
    return args


def build(frames):
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = 1, frames
    R.enable_rigify()
    assert bpy.ops.object.armature_basic_human_metarig_add() == {'FINISHED'}
    metarig = bpy.context.active_object
    metarig.name = "Metarig"
    before = set(bpy.data.objects)
    assert bpy.ops.pose.rigify_generate() == {'FINISHED'}
    (rig,) = [o for o in set(bpy.data.objects) - before if o.type == 'ARMATURE']
    rig.name = "Rig"
    bones = rig.data.bones
    spine = ["DEF-spine", "DEF-spine.001", "DEF-spine.002", "DEF-spine.003"]
    rest_as = np.array([bones[b].head_local for b in spine] + [bones[spine[-1]].tail_local], dtype=np.float64)
    line_ws = R.rest_line_ws(rig, rest_as)
    cam = R.add_fitted_camera(line_ws, R.view_direction(line_ws, (0, 1, 0), tilt=0.2), orthographic=False,
                              frames=(1, frames))
    shape, delta_time = R.stroke_shape("arc_steady")
    points_ws = R.fitted_stroke_ws(cam, line_ws, shape, width_factor=1.1).astype(np.float32)
    U.add_stroke("Stroke", points_ws, delta_time)
    return scene, cam, rig, metarig


def clear_action(obj):
    anim = obj.animation_data
    if anim is not None and anim.action is not None:
        bpy.data.actions.remove(anim.action)


def timed(arm, line, frames, repeats, over_keys=False):
    """Best time of a re-bake from no action (as blender_bake_bench), or over its own keys."""
    operations = U.addon("operations")
    summary = operations.bake_new(bpy.context, "Stroke", arm.name, line[0], line[1], frames=(1, frames),
                                  motion="Bench", replace_existing=True)
    times = []
    for _ in range(repeats):
        if not over_keys:
            clear_action(arm)
        start = time.perf_counter()
        operations.rebake(bpy.context, arm, "Bench")
        times.append(time.perf_counter() - start)
    return min(times), summary


def main():
    args = parse_args()
    scene, cam, rig, metarig = build(args.frames)
    meta_s, meta = timed(metarig, ("spine", "spine.003"), args.frames, args.repeats)
    rig_s, generated = timed(rig, ("DEF-spine", "DEF-spine.003"), args.frames, args.repeats)
    meta_over, _ = timed(metarig, ("spine", "spine.003"), args.frames, args.repeats, over_keys=True)
    rig_over, _ = timed(rig, ("DEF-spine", "DEF-spine.003"), args.frames, args.repeats, over_keys=True)
    print(f"rigify spine bench ({bpy.app.version_string}, {args.frames} frames, best of {args.repeats}):")
    print(f"  metarig   spine..spine.003          {meta_s * 1000:8.1f} ms  keyed {', '.join(meta.chain)}")
    print(f"  generated DEF-spine..DEF-spine.003  {rig_s * 1000:8.1f} ms  keyed {', '.join(generated.chain)}")
    print(f"  ratio generated / metarig: {rig_s / meta_s:.2f}x (goal at most {GOAL:g}x)")
    print(f"  re-baked over their own keys: metarig {meta_over * 1000:.1f} ms, generated {rig_over * 1000:.1f} ms, "
          f"ratio {rig_over / meta_over:.2f}x", flush=True)


main()
