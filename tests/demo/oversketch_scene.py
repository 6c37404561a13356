"""Draws an over-sketched key into a baked demo shot, as an animator would in the GUI:
    blender -b base.blend -P oversketch_scene.py -- OUT.blend FRAME [--layer NAME]

At FRAME, over the worm's body as baked (Blender's own evaluation of its bones), a stroke on a new
Grease Pencil layer of the stroke's object (NAME, default "Over-sketch"; in blue, its own material):
drawn from the body's From end (its tail) to its To end (its head), along the body for its first
35 %, then rearing up in a quarter circle, the head pointing up. The key is the same length as the
body in the view. Nothing here uses the add-on: the key is registered by its command line
(add-key), which re-bakes the motion.
"""

import argparse
import sys

import bpy
import numpy as np

p = argparse.ArgumentParser(prog="oversketch_scene.py")
p.add_argument("out")
p.add_argument("frame", type=int)
p.add_argument("--layer", default="Over-sketch")
p.add_argument("--armature", default="Worm")
p.add_argument("--stroke", default="Stroke")
args = p.parse_args(sys.argv[sys.argv.index("--") + 1:])
scene = bpy.context.scene
arm, gp = bpy.data.objects[args.armature], bpy.data.objects[args.stroke]
camera = scene.camera

# The body line at the frame: the chain's heads and its tip's tail, in world space.
scene.frame_set(args.frame)
chain = [b for b in arm.pose.bones if b.parent is None]
while len(chain[-1].children) == 1:
    chain.append(chain[-1].children[0])
m = arm.matrix_world
joints = np.array([m @ b.head for b in chain] + [m @ chain[-1].tail])

# The key in the body's own frame on the camera's view plane: x from the tail end to the head
# end, y across it (the side that faces up on screen).
view = np.array(camera.matrix_world.normalized(), dtype=np.float64)[:3, :3]
right, up = view[:, 0], view[:, 1]
flat = np.column_stack([joints @ right, joints @ up])  # on screen
length = float(np.linalg.norm(np.diff(flat, axis=0), axis=1).sum())
x_axis = (flat[-1] - flat[0]) / np.linalg.norm(flat[-1] - flat[0])
y_axis = np.array([-x_axis[1], x_axis[0]])
if y_axis[1] < 0:
    y_axis = -y_axis
straight, radius = 0.35 * length, 0.65 * length / (np.pi / 2)
s = np.linspace(0.0, length, 48)
a = np.clip((s - straight) / radius, 0.0, None)  # the angle turned along the quarter circle
local = np.where((s <= straight)[:, None], np.column_stack([s, np.zeros_like(s)]),
                 np.column_stack([straight + radius * np.sin(a), radius * (1 - np.cos(a))]))
on_screen = flat[0] + local[:, :1] * x_axis + local[:, 1:] * y_axis
depth = float(joints[0] @ view[:, 2])  # in the plane of the body's tail end, seen from the camera
points = on_screen[:, :1] * right + on_screen[:, 1:] * up + depth * view[:, 2]

# The stroke, on its own layer at the frame, in its own colour.
ink = bpy.data.materials.new("Key ink")
bpy.data.materials.create_gpencil_data(ink)
ink.grease_pencil.color = (0.05, 0.3, 0.95, 1.0)
gp.data.materials.append(ink)
active = gp.data.layers.active
layer = gp.data.layers.new(args.layer)
layer.use_lights = False  # its own colour (the scene has no lights: a lit stroke renders black)
gp.data.layers.active = active
drawing = layer.frames.new(args.frame).drawing
drawing.add_strokes([len(points)])
drawing.attributes["position"].data.foreach_set("vector", points.astype(np.float32).ravel())
radius_attr = drawing.attributes.get("radius") or drawing.attributes.new("radius", 'FLOAT', 'POINT')
radius_attr.data.foreach_set("value", np.full(len(points), 0.07, np.float32))
drawing.strokes[0].material_index = len(gp.data.materials) - 1
scene.frame_set(scene.frame_start)
bpy.ops.wm.save_as_mainfile(filepath=args.out)
print(f"over-sketched key at frame {args.frame} on layer {args.layer!r}: {args.out}")
