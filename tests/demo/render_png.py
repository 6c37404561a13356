"""Renders a baked shot as one picture:
    blender -b shot.blend -P render_png.py -- OUT.png [STEP] [--size WxH] [--highlight FRAME]
        [--label TEXT] [--label-at top-left|bottom]

Frames every STEP frames are rendered with Workbench (transparent film) and laid over one another,
later frames more opaque, on a white background: an onion skin of the motion along the stroke.

--highlight FRAME: that frame is the one in focus. The other frames stay faint and FRAME is laid
over them at full opacity; the Grease Pencil strokes are drawn once each, as they are shown at
FRAME: each object's first layer (the stroke the motion follows) under the bodies, its other
layers (keys drawn over the body, such as an over-sketched key on FRAME) on top of everything.
--size WxH: the picture's size in pixels (default 1280x720).
--label TEXT: a caption (drawn on top), in the top left corner or centred at the bottom.
"""

import argparse
import os
import sys
import tempfile

import bpy
import numpy as np
from mathutils import Matrix

p = argparse.ArgumentParser(prog="render_png.py")
p.add_argument("out")
p.add_argument("step", nargs="?", type=int, default=8)
p.add_argument("--size", default="1280x720", help="WxH pixels")
p.add_argument("--highlight", type=int, help="the frame in focus")
p.add_argument("--label", help="a caption")
p.add_argument("--label-at", choices=("top-left", "bottom"), default="top-left")
args = p.parse_args(sys.argv[sys.argv.index("--") + 1:])
out_path, step = args.out, args.step
scene = bpy.context.scene
scene.render.engine = 'BLENDER_WORKBENCH'
scene.display.shading.light = 'STUDIO'
scene.display.shading.color_type = 'MATERIAL'
scene.render.film_transparent = True
scene.render.resolution_percentage = 100
scene.render.resolution_x, scene.render.resolution_y = (int(x) for x in args.size.split("x"))
scene.render.image_settings.file_format = 'PNG'
scene.render.image_settings.color_mode = 'RGBA'

frames = list(range(scene.frame_start, scene.frame_end + 1, step))
if frames[-1] != scene.frame_end:
    frames.append(scene.frame_end)
w, h = scene.render.resolution_x, scene.render.resolution_y


def render(frame, tmp):
    """The frame rendered: h x w x 4 (straight alpha), top row last (Blender's order)."""
    scene.frame_set(frame)
    scene.render.filepath = os.path.join(tmp, f"f{frame:04d}.png")
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(scene.render.filepath)
    pixels = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(pixels)
    bpy.data.images.remove(image)
    return pixels.reshape(h, w, 4)


def over(canvas, rgba, opacity=1.0):
    alpha = rgba[..., 3:4] * opacity
    return canvas * (1 - alpha) + rgba[..., :3] * alpha


def add_label(text, where):
    """A text object in the camera's view (orthographic), at the top left of the frame or centred at
    its bottom."""
    cam = scene.camera
    font = bpy.data.curves.new("Label", 'FONT')
    font.body = text
    font.size = cam.data.ortho_scale * 0.028
    label = bpy.data.objects.new("Label", font)
    ink = bpy.data.materials.new("LabelInk")
    ink.diffuse_color = (0.1, 0.1, 0.1, 1.0)
    font.materials.append(ink)
    scene.collection.objects.link(label)
    width = cam.data.ortho_scale
    height = width * h / w
    # In the camera's frame: x right, y up, looking down -z; 1 unit in front of it.
    margin = 0.025 * width
    if where == "bottom":
        font.align_x = 'CENTER'
        at = (0.0, -height / 2 + margin, -1.0)
    else:
        at = (-width / 2 + margin, height / 2 - margin - font.size, -1.0)
    label.matrix_world = cam.matrix_world.normalized() @ Matrix.Translation(at)
    return label


canvas = np.ones((h, w, 3), np.float32)
with tempfile.TemporaryDirectory() as tmp:
    if args.highlight is None:
        for k, frame in enumerate(frames):
            fade = 0.2 + 0.8 * ((k + 1) / len(frames)) ** 2
            canvas = over(canvas, render(frame, tmp), fade)
    else:
        strokes = [obj for obj in scene.objects if obj.type == 'GREASEPENCIL' and not obj.hide_render]
        bodies = [obj for obj in scene.objects if obj.type != 'GREASEPENCIL' and not obj.hide_render]

        def show(objects, shown):
            for obj in objects:
                obj.hide_render = not shown

        def show_layers(first):
            """Each stroke object's first layer only (first=True), or its other layers only."""
            for obj in strokes:
                for k, layer in enumerate(obj.data.layers):
                    layer.hide = (k == 0) != first
        # The strokes followed, under everything.
        show(bodies, False)
        show_layers(True)
        canvas = over(canvas, render(args.highlight, tmp))
        # The bodies: the onion skin, faint, then the frame in focus.
        show(strokes, False)
        show(bodies, True)
        onion = [f for f in frames if f != args.highlight]
        for k, frame in enumerate(onion):
            canvas = over(canvas, render(frame, tmp), 0.15 + 0.35 * ((k + 1) / len(onion)) ** 2)
        canvas = over(canvas, render(args.highlight, tmp))
        # The other layers' strokes (and the label), on top.
        show(bodies, False)
        show(strokes, True)
        show_layers(False)
        if args.label:
            add_label(args.label, args.label_at)
        canvas = over(canvas, render(args.highlight, tmp))
result = bpy.data.images.new("demo", w, h, alpha=False)
result.pixels.foreach_set(np.concatenate([canvas, np.ones((h, w, 1), np.float32)], axis=2).ravel())
result.filepath_raw = out_path
result.file_format = 'PNG'
result.save()
print(f"demo picture: {out_path} ({len(frames)} frames)")
