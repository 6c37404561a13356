"""Builds the demo shot: blender -b --factory-startup -P make_scene.py -- STROKE.json OUT.blend [options]

A worm-like character (an 8-bone chain skinning a tube), the recorded pen stroke `loops2_steady`
(drawn in Blender 5.2's GUI, with its pen timing) in the plane x = 0, and an orthographic camera
looking at that plane. Nothing here uses the add-on: the bake is done by its command line.

  --frames N            the scene's frames, 1 to N (default 96)
  --camera Y Z SCALE    where the camera looks (the point (0, Y, Z)) and its orthographic scale
                        (default 0.6 -0.2 17)
"""

import argparse
import json
import math
import sys

import bpy
import numpy as np



def read_stroke(path):
    """A recorded pen stroke (tests/data/strokes/*.json): its points (N x 3, float32) and delta_time."""
    with open(path) as f:
        data = json.load(f)
    return np.array(data["position"], dtype=np.float32), np.array(data["delta_time"], dtype=np.float32)


def add_stroke(scene, points, delta_time, name="Stroke", radius=0.05):
    """The stroke, with its pen timing (delta_time), as a Grease Pencil v3 object `name` (one layer
    "Lines", keyframe 1, black ink)."""
    gp_data = (bpy.data.grease_pencils_v3 if bpy.app.version < (5, 0, 0) else bpy.data.grease_pencils).new(name)
    gp = bpy.data.objects.new(name, gp_data)
    scene.collection.objects.link(gp)
    material = bpy.data.materials.new("Ink")
    bpy.data.materials.create_gpencil_data(material)
    material.grease_pencil.color = (0.05, 0.05, 0.05, 1.0)
    gp_data.materials.append(material)
    drawing = gp_data.layers.new("Lines").frames.new(1).drawing
    drawing.add_strokes([len(points)])
    drawing.attributes["position"].data.foreach_set("vector", np.asarray(points, np.float32).ravel())
    radii = drawing.attributes.get("radius") or drawing.attributes.new("radius", 'FLOAT', 'POINT')
    radii.data.foreach_set("value", np.full(len(points), radius, np.float32))
    timing = drawing.attributes.new("delta_time", 'FLOAT', 'POINT')
    timing.data.foreach_set("value", np.asarray(delta_time, np.float32))
    return gp


def add_camera(scene, location, rotation, ortho_scale):
    """An orthographic camera at `location`, turned by the Euler angles `rotation`: the scene's camera."""
    cam_data = bpy.data.cameras.new("Camera")
    cam_data.type, cam_data.ortho_scale = 'ORTHO', ortho_scale
    camera = bpy.data.objects.new("Camera", cam_data)
    camera.location, camera.rotation_euler = location, rotation
    scene.collection.objects.link(camera)
    scene.camera = camera
    return camera


def new_scene(frames):
    """Blender emptied (factory settings), its scene 1 to `frames` at 24 fps."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    scene.render.fps = 24
    return scene


def add_worm(scene):
    """The character: 8 bones along +Y, 4 units long, away from the stroke (the bake moves it there)."""
    bones = 8
    length = 4.0
    arm_data = bpy.data.armatures.new("Worm")
    arm = bpy.data.objects.new("Worm", arm_data)
    scene.collection.objects.link(arm)
    arm.location = (0.0, -3.0, -6.0)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode='EDIT')
    previous = None
    for i in range(bones):
        bone = arm_data.edit_bones.new(f"spine.{i:02d}")
        bone.head, bone.tail = (0, length * i / bones, 0), (0, length * (i + 1) / bones, 0)
        bone.parent, bone.use_connect = previous, previous is not None
        previous = bone
    bpy.ops.object.mode_set(mode='OBJECT')

    # A tube around the chain, skinned to the bones by distance along it.
    rings, sides = 64, 16
    verts, faces = [], []
    for r in range(rings + 1):
        y = length * r / rings
        radius = 0.35 * (0.4 + 0.6 * math.sin(math.pi * min(1.0, 0.15 + 0.85 * r / rings)))
        for k in range(sides):
            a = 2 * math.pi * k / sides
            verts.append((radius * math.cos(a), y, radius * math.sin(a)))
    for r in range(rings):
        for k in range(sides):
            a, b = r * sides + k, r * sides + (k + 1) % sides
            faces.append((a, b, b + sides, a + sides))
    mesh = bpy.data.meshes.new("WormBody")
    mesh.from_pydata(verts, [], faces)
    body = bpy.data.objects.new("WormBody", mesh)
    scene.collection.objects.link(body)
    body.parent = arm
    modifier = body.modifiers.new("Armature", 'ARMATURE')
    modifier.object = arm
    for i in range(bones):
        group = body.vertex_groups.new(name=f"spine.{i:02d}")
        centre = length * (i + 0.5) / bones
        for v, co in enumerate(verts):
            w = max(0.0, 1.0 - abs(co[1] - centre) / (length / bones))
            if w > 0:
                group.add([v], w, 'REPLACE')
    skin = bpy.data.materials.new("Skin")
    skin.diffuse_color = (0.85, 0.35, 0.2, 1.0)
    mesh.materials.append(skin)


def main():
    p = argparse.ArgumentParser(prog="make_scene.py")
    p.add_argument("stroke")
    p.add_argument("out")
    p.add_argument("--frames", type=int, default=96)
    p.add_argument("--camera", type=float, nargs=3, default=(0.6, -0.2, 17.0), metavar=("Y", "Z", "SCALE"))
    args = p.parse_args(sys.argv[sys.argv.index("--") + 1:])
    scene = new_scene(args.frames)
    add_stroke(scene, *read_stroke(args.stroke))
    add_worm(scene)
    # The camera: orthographic, looking at the plane x = 0 from +X (screen right = +Y, up = +Z).
    add_camera(scene, (30.0, args.camera[0], args.camera[1]), (math.pi / 2, 0.0, math.pi / 2), args.camera[2])
    scene.frame_current = 1
    bpy.ops.wm.save_as_mainfile(filepath=args.out)
    print(f"demo scene: {args.out}")


if __name__ == "__main__":
    main()
