"""The README's GUI picture (issue 14, point 8): Blender's window with a two-hop pen stroke, the
overlay (the line of action over the posed rig, the path's ticks coloured by behaviour, the
contacts) and the Space-Time panel, looked at through the bake's camera at a frame in the air.

    xvfb-run blender -P tests/demo/gui_scene.py -- OUT.png

Run in Blender's GUI (a window under Xvfb) with the extension installed: `cmake --build build
--target demo-gui` does that and writes build/demo/gui.png (copied to tests/demo/gui.png for the
README). The screenshot is ImageMagick's `import` of the whole X screen.
"""

import os
import subprocess
import sys
import traceback

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
os.environ.setdefault("STS_SOURCE_DIR", os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "blender"))
import blender_util as U  # noqa: E402
import gui_util as G  # noqa: E402

OUT = sys.argv[sys.argv.index("--") + 1] if "--" in sys.argv else "gui.png"
FRAME = 84


def build():
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 120
    points, delta_time = U.recorded_stroke("hops2_steady")
    low, high = points.min(axis=0), points.max(axis=0)
    # Looking at the plane x = 0 from +X (screen right = +Y), the stroke a little left of the middle:
    # the sidebar covers the view's right.
    cam = U.add_camera(orthographic=True, ortho_scale=1.9 * (high[1] - low[1]),
                       location=(20.0, 0.5 * (low[1] + high[1]) + 0.22 * (high[1] - low[1]), 0.5 * (low[2] + high[2])))
    scene.camera = cam
    gp = U.add_stroke("Stroke", points, delta_time)
    material = bpy.data.materials.new("Pen")
    bpy.data.materials.create_gpencil_data(material)
    material.grease_pencil.color = (0.85, 0.85, 0.85, 1.0)
    gp.data.materials.append(material)
    for layer in gp.data.layers:
        layer.opacity = 0.6
    arm = U.add_chain("Rig", [(0, 0.5 * i, 0) for i in range(6)])
    arm.data.display_type = 'BBONE'
    for bone in arm.data.bones:
        bone.bbone_x = bone.bbone_z = 0.16
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b4")
    arm.spacetime_sketch.motions[0].live = True
    bpy.ops.object.select_all(action='DESELECT')
    arm.select_set(True)
    bpy.context.view_layer.objects.active = arm
    scene.frame_set(FRAME)


def steps():
    yield from G.open_sidebar()
    window, area, region = G.view3d()
    with G.in_view():
        build()
        bpy.ops.view3d.view_camera()
        bpy.ops.view3d.view_center_camera()
    area.spaces.active.overlay.show_floor = False
    yield from G.park()
    yield 1.5
    subprocess.run(["import", "-window", "root", OUT], check=True, timeout=60)
    print(f"gui_scene: wrote {OUT}")


def run():
    generator = steps()

    def step():
        try:
            return max(0.01, float(next(generator)))
        except StopIteration:
            os._exit(0)
        except BaseException:
            traceback.print_exc()
            os._exit(1)
    bpy.app.timers.register(step, first_interval=2.0)


run()
