"""Benchmark, Blender's GUI (issue 14 point 7): what the viewport overlay costs a redraw.

    xvfb-run blender -P tests/bench/overlay_bench.py -- [--frames F] [--bones B] [--draws N]

A 32-bone chain baked over 250 frames (a bouncing stroke: path ticks, contacts) and an over-sketched
key, shown with Show Line on; the 3D view redrawn N times while the frame changes (so the line of
action is a new batch each time), the overlay's draw callback timed in each (its Python and the GPU
calls it issues; the batches of the path are made at the first draw after a bake, timed apart).
The first GPU call of a redraw's callback waits for the software renderer to finish the view's
drawing so far (Blender's own, due before the frame is shown anyway): every other redraw a control,
one transparent point drawn first in the callback, takes that wait, and the overlay's own work is
timed after it. Prints the best and median of that per draw against the 0.5 ms budget, beside it the
callback as it is (the wait included) and the control's time, that with Show Line off the draw
handler is gone (no cost), and a Live re-bake's time in the GUI against its 16 ms. Never fails on
time: the machine is shared. `cmake --build build --target bench-overlay` runs it in each Blender
with a GUI.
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
            start = time.perf_counter()  # (the operator alone also pushes an undo step: the macro pushes one anyway)
            assert bpy.ops.spacetime_sketch.live_bake(scope='LAYER') == {'FINISHED'}
            operator.append(time.perf_counter() - start)
    return np.array(work), np.array(operator)


def main():
    args = parse_args()
    overlay = U.addon("overlay")
    state = {"k": 0, "times": [], "with_wait": [], "control": [], "first": None}

    def timed():
        import gpu
        from gpu_extras.batch import batch_for_shader
        context = bpy.context
        region = context.region
        viewport = (region.width, region.height)
        entry = next(iter(overlay._cache.values()), None)
        if entry is None:
            return
        t0 = time.perf_counter()
        gpu.state.blend_set('ALPHA'); gpu.state.depth_test_set('NONE')
        line_shader = gpu.shader.from_builtin('POLYLINE_UNIFORM_COLOR')
        if entry.batches is None:
            entry.batches = overlay._batches(entry)
            return
        parts = [time.perf_counter() - t0]
        for shader, batch, colour, width, size in entry.batches:
            t = time.perf_counter()
            shader.bind()
            if colour is not None:
                shader.uniform_float("color", colour)
            if width is not None:
                shader.uniform_float("viewportSize", viewport); shader.uniform_float("lineWidth", width)
            elif size is not None:
                gpu.state.point_size_set(size)
            batch.draw(shader)
            parts.append(time.perf_counter() - t)
        t = time.perf_counter()
        k = entry.index(context.scene.frame_current)
        b2 = entry.line_batches.get(k) or entry.line_batches.setdefault(k, batch_for_shader(line_shader, 'LINE_STRIP', {"pos": entry.line_ws[k].astype(np.float32)}))
        line_shader.bind(); line_shader.uniform_float("color", overlay.LINE); line_shader.uniform_float("viewportSize", viewport); line_shader.uniform_float("lineWidth", 4.0)
        b2.draw(line_shader)
        parts.append(time.perf_counter() - t)
        t = time.perf_counter()
        gpu.state.point_size_set(1.0); gpu.state.blend_set('NONE')
        parts.append(time.perf_counter() - t)
        state.setdefault("parts", []).append(parts)
        state["times"].append(time.perf_counter() - t0)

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
            times, with_wait, control_wait = (np.array(state[k]) for k in ("times", "with_wait", "control"))
            first = state["first"]
            rebaked = float("nan") if state.get("rebaked_time") is None else state["rebaked_time"]
            rest, waited = times, with_wait
            P = np.array([p for p in state["parts"] if len(p) == len(state["parts"][-1])])
            print("PARTS median ms", np.round(1e3 * np.median(P, axis=0), 3).tolist(), [type(x[0]).__name__ + str(x[2]) + str(x[3]) + str(x[4]) for x in next(iter(overlay._cache.values())).batches])
            live = live_rebakes(args)
            bpy.context.scene.spacetime_sketch.show_line = False
            gone = not overlay.active()
            print(f"\n{bpy.app.version_string}: overlay of a {args.bones}-bone motion over {args.frames} frames, "
                  f"{len(rest)} redraws timed")
            print(f"  first draw (the path's batches made, Blender's shaders first used): {1e3 * first:.3f} ms; "
                  f"first draw after a re-bake (the batches made again): {1e3 * rebaked:.3f} ms")
            if len(rest):
                print(f"  per draw, the overlay's own work: best {1e3 * rest.min():.3f} ms, median {1e3 * np.median(rest):.3f} "
                      f"ms; goal at most 0.5 ms: {np.median(rest) / BUDGET:.2f}x the budget (median)")
                print(f"  (the callback as it is, its first GPU call waiting for the software renderer to finish the view's "
                      f"drawing so far: median {1e3 * np.median(waited):.3f} ms; the control, one transparent point drawn "
                      f"first in the callback, takes that wait: median {1e3 * np.median(control_wait):.3f} ms)")
            print(f"  Show Line off: draw handler {'removed (no cost)' if gone else 'STILL THERE'}")
            work, operator = live
            print(f"  a Live re-bake in the GUI (Live Re-bake's work on the stroke's layer, Draw (Live)'s second step; "
                  f"{args.bones} bones, {args.frames} frames, keys in place, the overlay's data made): best "
                  f"{1e3 * work.min():.1f} ms, median {1e3 * np.median(work):.1f} ms; goal at most 16 ms: "
                  f"{work.min() / 0.016:.2f}x the budget (best); as an operator of its own, with its undo step: best "
                  f"{1e3 * operator.min():.1f} ms, median {1e3 * np.median(operator):.1f} ms")
            sys.stdout.flush()
            os._exit(0 if gone and len(rest) else 1)
        state["k"] = k + 1
        return 0.02

    bpy.app.timers.register(step, first_interval=1.0)


main()
