"""Stacks pictures of one width one above the other (the first on top), a thin grey rule between:
    blender -b --factory-startup -P stack_png.py -- OUT.png TOP.png BELOW.png [...]
"""

import sys

import bpy
import numpy as np

out_path, *inputs = sys.argv[sys.argv.index("--") + 1:]
panels = []
for path in inputs:
    image = bpy.data.images.load(path)
    w, h = image.size
    pixels = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(pixels)
    bpy.data.images.remove(image)
    panels.append(pixels.reshape(h, w, 4))
width = panels[0].shape[1]
if any(p.shape[1] != width for p in panels):
    raise SystemExit("stack_png.py: the pictures must have one width")
rule = np.full((3, width, 4), 0.6, np.float32)
rule[..., 3] = 1.0
rows = []
for k, panel in enumerate(reversed(panels)):  # Blender's rows run from the bottom up
    if k:
        rows.append(rule)
    rows.append(panel)
stacked = np.concatenate(rows, axis=0)
result = bpy.data.images.new("stacked", width, stacked.shape[0], alpha=False)
result.pixels.foreach_set(stacked.ravel())
result.filepath_raw = out_path
result.file_format = 'PNG'
result.save()
print(f"stacked picture: {out_path} ({len(panels)} panels, {width}x{stacked.shape[0]})")
