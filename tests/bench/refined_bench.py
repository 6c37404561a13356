"""Benchmark, Blender side (issue 13, point 7): a refined motion against its space-time curve alone,
side by side in one run.

    blender -b --python-exit-code 1 -P tests/bench/refined_bench.py -- [--repeats K] [--frames F]

The extension must be installed and enabled for this Blender (BLENDER_USER_RESOURCES), as for the
Blender tests (`cmake --build build --target bench-blender` does that). One armature: a 32-bone chain
b0..b31 and a 16-bone wing w0..w15 hanging off b16. Two stored motions of the chain along the same
stroke (the Blender bake benchmark's, seen by an orthographic camera), over F frames (default 250):
"curve", the space-time curve alone; "refined", the same with a wave layer, a twist of two cans and
the wing as a secondary line (three key lines drawn relative to the body, Follow Body, looping every
20 frames), all baked in one bake. Each is timed as operations.rebake (read the stored motion,
gather, solve, write the keys; the refined one then gathers, solves and writes the wing),
interleaved, best of K (default 5). Prints both times and their ratio (the goal is at most 2x).
Nothing fails on time: the machine is shared.
"""

import argparse
import math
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
from sketch_util import draw  # noqa: E402

GOAL = 2.0
BONES, WING, BONE = 32, 16, 0.25


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="refined_bench.py")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--frames", type=int, default=250)
    args = p.parse_args(argv)
    args.repeats = max(1, args.repeats)
    return args


def build(frames):
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = 1, frames
    U.add_camera(orthographic=True, location=(60, 0, 0), ortho_scale=50.0)
    bones = [dict(name=f"b{i}", head=(0.0, -20.0 + BONE * i, 0.0), tail=(0.0, -20.0 + BONE * (i + 1), 0.0),
                  parent=f"b{i - 1}" if i else None, connect=bool(i)) for i in range(BONES)]
    root = (0.0, -20.0 + BONE * 16.5, 0.0)
    bones += [dict(name=f"w{i}", head=(0.0, root[1], BONE * i), tail=(0.0, root[1], BONE * (i + 1)),
                   parent=f"w{i - 1}" if i else "b16", connect=bool(i)) for i in range(WING)]
    arm = R.add_armature("Rig", bones)
    s = np.linspace(0.0, 1.0, 300)
    points = np.column_stack([np.zeros_like(s), -20.0 + 40.0 * s, 3.0 * np.sin(2.0 * np.pi * s) + 1.5 * np.sin(5.0 * s)])
    U.add_stroke("Stroke", points, np.concatenate([[0.0], np.cumsum(0.01 * (1.0 + 0.6 * np.sin(7.0 * s[1:])))]))
    ops = U.addon("operations")
    chain = ("b0", f"b{BONES - 1}")
    for name in ("curve", "refined"):
        ops.bake_new(bpy.context, "Stroke", "Rig", *chain, frames=(1, frames), motion=name, replace_existing=True)
    body = BONE * BONES
    x = np.linspace(0.0, 3.0 * body, 300)
    draw("Sketch", "Wave", 1, np.column_stack([np.zeros_like(x), x - 20.0, 12.0 + 0.1 * body * np.sin(2 * np.pi * 3 * x / (3 * body))]))
    ops.add_wave(bpy.context, arm, "refined", "Sketch", "Wave", 1, cycles=2.0)
    ops.add_twist(bpy.context, arm, "refined", [(0.0, 1, 0.0), (1.0, frames, 90.0)])
    # The wing's key lines at frames 1, 8, 15, drawn from where its root is then, at three angles.
    for frame, angle in ((1, 1.2), (8, 1.9), (15, 1.5)):
        bpy.context.scene.frame_set(frame)
        head = np.array(arm.matrix_world @ arm.pose.bones["w0"].head)
        u = np.linspace(0.0, BONE * WING, 30)
        draw("Wings", "Flap", frame, np.column_stack([np.zeros_like(u), head[1] + u * math.cos(angle),
                                                      head[2] + u * math.sin(angle)]))
    ops.add_secondary(bpy.context, arm, "refined", "w0", f"w{WING - 1}", "Wings", "Flap", loop=20.0, follow_body=True)
    return arm


def main():
    args = parse_args()
    arm = build(args.frames)
    ops = U.addon("operations")
    times = {"curve": [], "refined": []}
    for _ in range(args.repeats):
        for name in times:
            arm.animation_data_clear()
            start = time.perf_counter()
            summary = ops.rebake(bpy.context, arm, name)
            times[name].append(time.perf_counter() - start)
    assert any("baked the secondary line w0" in n for n in summary.notes), summary.notes
    curve, refined = min(times["curve"]), min(times["refined"])
    print(f"\n{bpy.app.version_string}: {BONES}-bone chain and a {WING}-bone wing, {args.frames} frames; best of "
          f"{args.repeats}, interleaved")
    print(f"  the space-time curve alone           {curve:8.4f} s")
    print(f"  curve, wave, two cans, looping wing  {refined:8.4f} s")
    print(f"goal: the refined motion at most {GOAL:g}x the curve alone: {refined / curve:.2f}x "
          f"(medians {np.median(times['refined']) / np.median(times['curve']):.2f}x)")


main()
