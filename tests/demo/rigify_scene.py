"""Builds the Rigify picture's shot:
    blender -b --factory-startup -P rigify_scene.py -- STROKE.json OUT.blend [--frames N]

A character rigged by Rigify: the Basic Human metarig generated headless (pose.rigify_generate)
into the armature `Rig`, its arms and legs switched to FK so that they ride on the spine, and a
body of tapered capsules, one per deform bone, each skinned whole to its bone (the spine's four
DEF bones, the line the bake follows, in orange). The recorded pen stroke (make_scene.py's
reader, as drawn in Blender's GUI, with its pen timing) is laid in the character's side plane
x = 0 as seen from the left (-X: screen right is -Y, the way the character faces), scaled so that
the figure leaps along it head first; an orthographic camera looks at that plane from the left.
The figure's arms and legs are posed in a leap (FK controls turned; the spine, hips and chest
stay at rest, as the bake requires). Nothing here uses the add-on: the bake is done by its
command line, on the DEF spine (`--chain DEF-spine:DEF-spine.003`), which keys torso and the
spine_fk controls.

  --frames N   the scene's frames, 1 to N (default 96)
"""

import argparse
import math
import os
import sys

import addon_utils
import bpy
import numpy as np
from mathutils import Matrix, Vector

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import make_scene  # noqa: E402  (the stroke reader, the Grease Pencil stroke, the camera)

# The stroke's size on the figure (recorded strokes are about 14 units across; the Basic Human is
# 2 units tall, its spine 0.65 long) and where it lies: the arc's middle above the rig's origin.
STROKE_SCALE = 0.35
STROKE_CENTRE = (0.0, 1.6)  # (y, z) of the stroke's bounding box centre
SPINE = ("DEF-spine", "DEF-spine.001", "DEF-spine.002", "DEF-spine.003")

# Per deform bone (by name, without side suffix or segment number): the capsule's radius at its
# head and at its tail. Bones not listed get no capsule.
RADII = {
    "DEF-spine": (0.13, 0.125), "DEF-spine.001": (0.125, 0.12), "DEF-spine.002": (0.12, 0.135),
    "DEF-spine.003": (0.135, 0.11), "DEF-spine.004": (0.05, 0.05), "DEF-spine.005": (0.05, 0.05),
    "DEF-spine.006": (0.105, 0.095),
    "DEF-thigh": (0.08, 0.06), "DEF-shin": (0.055, 0.04), "DEF-foot": (0.04, 0.035), "DEF-toe": (0.035, 0.03),
    "DEF-shoulder": (0.045, 0.045), "DEF-upper_arm": (0.045, 0.038), "DEF-forearm": (0.036, 0.03),
    "DEF-hand": (0.03, 0.028),
}

# The leap's pose: FK controls and where each points in the upright body (armature space: the
# character faces -Y, its left is +X), parents first.
LEAP = (
    ("thigh_fk.L", (0.0, -0.8, -0.6)), ("shin_fk.L", (0.0, -0.75, -0.66)),
    ("thigh_fk.R", (0.0, 0.5, -0.87)), ("shin_fk.R", (0.0, 0.95, -0.3)),
    ("upper_arm_fk.L", (0.15, -0.8, 0.6)), ("forearm_fk.L", (0.1, -0.9, 0.45)),
    ("upper_arm_fk.R", (-0.2, 0.6, -0.78)), ("forearm_fk.R", (-0.1, 0.3, -0.95)),
)


def kind(name):
    """A deform bone's entry in RADII: DEF-thigh.L.001 -> DEF-thigh, DEF-spine.003 -> itself."""
    if name in RADII:
        return name
    return name.split(".")[0]


def generate_rig():
    """The rig Rigify generates from its Basic Human metarig, named Rig, limbs in FK, the head and
    neck following the chest, its widgets hidden from renders."""
    addon_utils.enable("rigify", default_set=True)
    assert bpy.ops.object.armature_basic_human_metarig_add() == {'FINISHED'}
    metarig = bpy.context.active_object
    before = set(bpy.data.objects)
    assert bpy.ops.pose.rigify_generate() == {'FINISHED'}
    (rig,) = [o for o in set(bpy.data.objects) - before if o.type == 'ARMATURE']
    rig.name = "Rig"
    metarig.hide_set(True)
    for obj in set(bpy.data.objects) - before - {rig}:  # the controls' widget shapes
        obj.hide_render = True
    for limb in ("upper_arm_parent", "thigh_parent"):
        for side in ("L", "R"):
            rig.pose.bones[f"{limb}.{side}"]["IK_FK"] = 1.0  # FK: the limb hangs from the spine
    rig.pose.bones["torso"]["neck_follow"] = 1.0
    rig.pose.bones["torso"]["head_follow"] = 1.0
    # A leap: legs split (the left one forward), the left arm reaching ahead, the right one swung
    # back; each FK control turned, top-down, to point its way in the upright body.
    for bone, direction in LEAP:
        bpy.context.view_layer.update()
        control = rig.pose.bones[bone]
        turn = control.y_axis.rotation_difference(Vector(direction).normalized())
        turned = turn.to_matrix() @ control.matrix.to_3x3()
        control.matrix = Matrix.Translation(control.head) @ turned.to_4x4()
    return rig


def capsule(head, tail, r_head, r_tail, sides=16, cap_rings=4, rings=4):
    """A tapered capsule from head to tail (rest, armature space): its vertices and quads."""
    axis = tail - head
    length = float(np.linalg.norm(axis))
    y = axis / length
    x = np.cross(y, (0.0, 0.0, 1.0) if abs(y[2]) < 0.9 else (1.0, 0.0, 0.0))
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    profile = [(r_head * math.sin(a), r_head * math.cos(a))  # (along the axis, radius)
               for a in np.linspace(-math.pi / 2, 0.0, cap_rings + 1)]
    profile += [(length * t, r_head + (r_tail - r_head) * t) for t in np.linspace(0.0, 1.0, rings + 1)[1:-1]]
    profile += [(length + r_tail * math.sin(a), r_tail * math.cos(a))
                for a in np.linspace(0.0, math.pi / 2, cap_rings + 1)]
    angles = np.linspace(0.0, 2 * math.pi, sides, endpoint=False)
    verts = [head + s * y + max(rho, 1e-4) * (math.cos(a) * x + math.sin(a) * z)
             for s, rho in profile for a in angles]
    faces = [(r * sides + k, r * sides + (k + 1) % sides, (r + 1) * sides + (k + 1) % sides, (r + 1) * sides + k)
             for r in range(len(profile) - 1) for k in range(sides)]
    return verts, faces


def capsule_body(scene, rig, parts, materials, sides=16):
    """One mesh of capsules deformed by the rig, each weighted wholly to its bone: parts, per bone
    (name, radius at its head, at its tail, material index); materials, (name, RGBA) each."""
    verts, faces, material_of, groups = [], [], [], []
    bones = rig.data.bones
    for name, r_head, r_tail, material in parts:
        bone = bones[name]
        v, f = capsule(np.array(bone.head_local), np.array(bone.tail_local), r_head, r_tail, sides=sides)
        start = len(verts)
        verts += v
        faces += [tuple(start + i for i in face) for face in f]
        material_of += [material] * len(f)
        groups.append((name, list(range(start, len(verts)))))
    mesh = bpy.data.meshes.new("Body")
    mesh.from_pydata([tuple(v) for v in verts], [], faces)
    body = bpy.data.objects.new("Body", mesh)
    scene.collection.objects.link(body)
    body.parent = rig
    body.modifiers.new("Armature", 'ARMATURE').object = rig
    for name, indices in groups:
        body.vertex_groups.new(name=name).add(indices, 1.0, 'REPLACE')
    for name, colour in materials:
        material = bpy.data.materials.new(name)
        material.diffuse_color = colour
        mesh.materials.append(material)
    mesh.polygons.foreach_set("material_index", np.array(material_of, np.int32))
    mesh.polygons.foreach_set("use_smooth", np.ones(len(faces), bool))
    return body


def add_body(scene, rig):
    """The capsules of every deform bone RADII lists: grey, the spine's DEF bones orange."""
    parts = [(b.name, *RADII[kind(b.name)], int(b.name in SPINE)) for b in rig.data.bones
             if b.name.startswith("DEF-") and kind(b.name) in RADII]
    return capsule_body(scene, rig, parts, (("Skin", (0.72, 0.74, 0.8, 1.0)), ("Spine", (0.85, 0.35, 0.2, 1.0))))


def main():
    p = argparse.ArgumentParser(prog="rigify_scene.py")
    p.add_argument("stroke")
    p.add_argument("out")
    p.add_argument("--frames", type=int, default=96)
    args = p.parse_args(sys.argv[sys.argv.index("--") + 1:])
    scene = make_scene.new_scene(args.frames)
    rig = generate_rig()
    add_body(scene, rig)

    # The stroke as drawn in the Left view (screen right = -Y, up = +Z), scaled onto the figure.
    points, delta_time = make_scene.read_stroke(args.stroke)
    right_up = points[:, 1:3] * STROKE_SCALE
    right_up -= 0.5 * (right_up.min(axis=0) + right_up.max(axis=0))
    placed = np.column_stack([np.zeros(len(points)), STROKE_CENTRE[0] - right_up[:, 0],
                              STROKE_CENTRE[1] + right_up[:, 1]])
    make_scene.add_stroke(scene, placed, delta_time, radius=0.02)

    # The camera: orthographic, looking at the plane x = 0 from -X (screen right = -Y, up = +Z).
    width = float(np.ptp(right_up[:, 0]))
    # It frames the figures leaping along the arc (their legs reach below its ends and beyond its
    # start), a little left of and below the arc's middle, with room for a caption at the bottom.
    make_scene.add_camera(scene, (-30.0, STROKE_CENTRE[0] + 0.3, STROKE_CENTRE[1] - 0.35),
                          (math.pi / 2, 0.0, -math.pi / 2), 1.5 * width)
    scene.frame_current = 1
    bpy.context.view_layer.objects.active = rig
    bpy.ops.wm.save_as_mainfile(filepath=args.out)
    print(f"rigify demo scene: {args.out}")


if __name__ == "__main__":
    main()
