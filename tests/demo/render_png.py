"""Renders the baked demo as one picture: blender -b demo.blend -P render_png.py -- OUT.png [STEP]

Frames every STEP frames are rendered with Workbench (transparent film) and laid over one another,
later frames more opaque, on a white background: an onion skin of the motion along the stroke.
"""

import os
import sys
import tempfile

import bpy
import numpy as np

args = sys.argv[sys.argv.index("--") + 1:]
out_path = args[0]
step = int(args[1]) if len(args) > 1 else 8
scene = bpy.context.scene
scene.render.engine = 'BLENDER_WORKBENCH'
scene.display.shading.light = 'STUDIO'
scene.display.shading.color_type = 'MATERIAL'
scene.render.film_transparent = True
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 1280, 720, 100
scene.render.image_settings.file_format = 'PNG'
scene.render.image_settings.color_mode = 'RGBA'

frames = list(range(scene.frame_start, scene.frame_end + 1, step))
if frames[-1] != scene.frame_end:
    frames.append(scene.frame_end)
w, h = scene.render.resolution_x, scene.render.resolution_y
canvas = np.ones((h, w, 3), np.float32)
with tempfile.TemporaryDirectory() as tmp:
    for k, frame in enumerate(frames):
        scene.frame_set(frame)
        scene.render.filepath = os.path.join(tmp, f"f{frame:04d}.png")
        bpy.ops.render.render(write_still=True)
        image = bpy.data.images.load(scene.render.filepath)
        pixels = np.empty(w * h * 4, np.float32)
        image.pixels.foreach_get(pixels)
        bpy.data.images.remove(image)
        rgba = pixels.reshape(h, w, 4)
        fade = 0.2 + 0.8 * ((k + 1) / len(frames)) ** 2
        alpha = rgba[..., 3:4] * fade
        canvas = canvas * (1 - alpha) + rgba[..., :3] * alpha
result = bpy.data.images.new("demo", w, h, alpha=False)
result.pixels.foreach_set(np.concatenate([canvas, np.ones((h, w, 1), np.float32)], axis=2).ravel())
result.filepath_raw = out_path
result.file_format = 'PNG'
result.save()
print(f"demo picture: {out_path} ({len(frames)} frames)")
