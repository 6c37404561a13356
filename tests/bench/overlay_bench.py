"""Benchmark, Blender's GUI (issue 14 point 7): what the viewport overlay costs a redraw.

    xvfb-run blender -P tests/bench/overlay_bench.py -- [--frames F] [--bones B] [--draws N]

A 32-bone chain baked over 250 frames (a bouncing stroke: path ticks, contacts) and an over-sketched
key, shown with Show Line on; the 3D view redrawn N times while the frame changes (so the line of
action is a new batch each time), the overlay's draw callback timed in each (its Python and the GPU
calls it issues; the batches of the path are made at the first draw after a bake, timed apart).
Prints the best and median per draw against the 0.5 ms budget, that with Show Line off the draw
handler is gone (no cost), and a Live re-bake's time in the GUI against its 10 ms (issue 20), with
the machine's load average. Never fails on time: the machine is shared. `cmake --build build
--target bench-overlay` runs it in each Blender with a GUI.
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

BUDGET = 0.5e-3


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="overlay_bench.py")
    p.add_argument("--frames", type=int, default=250)
    p.add_argument("--bones", type=int, default=32)
    p.add_argument("--draws", type=int, default=120)
    return p.parse_args(argv)


def build(args):
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, args.frames
    cam = U.add_camera(orthographic=True)
    scene.camera = cam
    y = np.linspace(-9.0, 9.0, 300)
    hops = np.abs(np.sin(np.pi * (y + 9.0) / 6.0)) * 3.0 - 1.0  # three hops (contacts at the cusps)
    U.add_stroke("Stroke", np.column_stack([np.zeros_like(y), y, hops]))
    U.add_chain("Rig", [(0.0, 0.1 * i, 0.0) for i in range(args.bones + 1)])
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone=f"b{args.bones - 1}", frames=(1, args.frames))
    scene.spacetime_sketch.show_line = True


def live_rebakes(args, runs=15):
    """The motion made Live and re-baked as a finished stroke re-bakes it, in the GUI (3D view
    context, the Grease Pencil object active): seconds per run."""
    arm, gp = bpy.data.objects["Rig"], bpy.data.objects["Stroke"]
    arm.spacetime_sketch.motions[0].live = True
    bpy.context.view_layer.objects.active = gp
    gp.data.layers.active = gp.data.layers["Lines"]
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == 'VIEW_3D')
    region = next(r for r in area.regions if r.type == 'WINDOW')
    live = U.addon("live")
    work, operator = [], []
    with bpy.context.temp_override(window=window, area=area, region=region):
        for _ in range(runs):
            start = time.perf_counter()
            assert live.rebake_live(bpy.context, gp.name, "Lines", print) == [(arm.name, arm.spacetime_sketch.motions[0].name)]
            work.append(time.perf_counter() - start)
            # From the end of a stroke to the new pose: the macro's second step as an operator of its
            # own (its undo step: the macro pushes one anyway), then the depsgraph evaluating the pose.
            start = time.perf_counter()
            assert bpy.ops.spacetime_sketch.live_bake(scope='LAYER') == {'FINISHED'}
            bpy.context.view_layer.update()
            operator.append(time.perf_counter() - start)
    return np.array(work), np.array(operator)


def main():
    args = parse_args()
    overlay = U.addon("overlay")
    state = {"k": 0, "times": [], "first": None}

    def timed():
        start = time.perf_counter()
        overlay._draw()
        seconds = time.perf_counter() - start
        if state["first"] is None or state.get("after_rebake"):  # (the batches made: timed apart)
            state["rebaked_time" if state.pop("after_rebake", False) else "first"] = seconds
        else:
            state["times"].append(seconds)

    def step():
        k = state["k"]
        if k == 0:
            build(args)
            overlay.sync()
            bpy.types.SpaceView3D.draw_handler_remove(overlay._handle, 'WINDOW')  # (timed in its place)
            overlay._handle = bpy.types.SpaceView3D.draw_handler_add(timed, (), 'WINDOW', 'POST_VIEW')
        elif k <= args.draws:
            if k == args.draws // 2:  # (a re-bake: its first draw makes the path's batches again)
                state["after_rebake"] = True
                U.addon("operations").rebake(bpy.context, bpy.data.objects["Rig"], f"b0-b{args.bones - 1}")
            bpy.context.scene.frame_set(1 + k % args.frames)
            for window in bpy.context.window_manager.windows:
                for area in window.screen.areas:
                    if area.type == 'VIEW_3D':
                        area.tag_redraw()
        else:
            times = np.array(state["times"])
            first = state["first"]
            rebaked = float("nan") if state.get("rebaked_time") is None else state["rebaked_time"]
            rest = times
            live = live_rebakes(args)
            bpy.context.scene.spacetime_sketch.show_line = False
            gone = not overlay.active()
            print(f"\n{bpy.app.version_string}: overlay of a {args.bones}-bone motion over {args.frames} frames, "
                  f"{len(rest)} redraws timed")
            print(f"  first draw (the path's batches made, Blender's shaders first used): {1e3 * first:.3f} ms; "
                  f"first draw after a re-bake (the batches made again): {1e3 * rebaked:.3f} ms")
            if len(rest):
                print(f"  per draw: best {1e3 * rest.min():.3f} ms, median {1e3 * np.median(rest):.3f} ms; goal at most "
                      f"0.5 ms: {np.median(rest) / BUDGET:.2f}x the budget (median)")
            print(f"  Show Line off: draw handler {'removed (no cost)' if gone else 'STILL THERE'}")
            work, operator = live
            print(f"  a Live re-bake in the GUI (Live Re-bake's work on the stroke's layer, Draw (Live)'s second step; "
                  f"{args.bones} bones, {args.frames} frames, keys in place, the overlay's data made): best "
                  f"{1e3 * work.min():.1f} ms, median {1e3 * np.median(work):.1f} ms; goal at most 10 ms: "
                  f"{np.median(work) / 0.010:.2f}x the goal (median); end to end (the operator with its undo step, then "
                  f"the new pose evaluated): best {1e3 * operator.min():.1f} ms, median {1e3 * np.median(operator):.1f} "
                  f"ms")
            try:
                with open("/proc/loadavg") as f:
                    print(f"  load average (1, 5, 15 minutes): {' '.join(f.read().split()[:3])}")
            except OSError:
                pass
            sys.stdout.flush()
            os._exit(0 if gone and len(rest) else 1)
        state["k"] = k + 1
        return 0.02

    bpy.app.timers.register(step, first_interval=1.0)


main()
