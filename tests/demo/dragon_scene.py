"""Builds and bakes the dragon picture's shot (issue 13, point 8), with the extension installed in
BLENDER_USER_RESOURCES:
    blender -b -P dragon_scene.py -- OUT.blend

The scene of tests/blender/test_dragon.py: Rigify's Bird metarig (scaled up 20 times) flying along
one stroke seen from the side, a wave through its tail and body, a twist of three cans, and its
left wing drawn through a front camera (following the body, looping, mirrored onto the right
wing), all baked by the add-on in one bake. Added for the picture only: a body of tapered
capsules (one per bone of the body line, wings, neck, head and legs, each skinned whole to its
bone: the body line orange, the wings blue) and an orthographic camera from the front left, above,
made the scene's camera.
"""

import os
import sys

import bpy
from mathutils import Matrix, Vector

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "blender"))
sys.path.insert(0, HERE)
import test_dragon as D  # noqa: E402
from rigify_scene import capsule_body  # noqa: E402

PARTS = ("spine", "neck", "head", "Wing", "shoulder", "thigh", "shin", "foot")


def add_body(scene, rig, line, wings):
    """Capsules for the body line (orange), the wings (blue) and the rest of PARTS (grey)."""
    parts = []
    for bone in rig.data.bones:
        if bone.name.split(".")[0] not in PARTS:
            continue
        r = max((0.05 if bone.name.startswith("Wing") else 0.12) * bone.length, 0.004)
        parts.append((bone.name, 1.1 * r, 0.8 * r, 1 if bone.name in line else 2 if bone.name in wings else 0))
    capsule_body(scene, rig, parts, (("Skin", (0.72, 0.74, 0.8, 1.0)), ("Line", (0.85, 0.35, 0.2, 1.0)),
                                     ("Wing", (0.25, 0.45, 0.85, 1.0))), sides=12)


def main():
    out = sys.argv[sys.argv.index("--") + 1]
    scene, rig, _ = D.dragon()
    summary = D.ops().rebake_all(bpy.context, [rig])[0]
    wings = set(D.WING) | {b.replace(".L", ".R") for b in D.WING}
    add_body(scene, rig, set(summary.chain), wings)
    rig.show_in_front = False
    rig.hide_render = True
    # The picture's camera: orthographic, from the front left and above, on the flight's middle.
    cam = bpy.data.cameras.new("Picture")
    cam.type, cam.ortho_scale = 'ORTHO', 25.0
    obj = bpy.data.objects.new("Picture", cam)
    scene.collection.objects.link(obj)
    centre = Vector((0.0, 0.0, 3.0))
    eye = centre + 40.0 * Vector((0.75, -0.45, 0.48)).normalized()
    obj.matrix_world = Matrix.Translation(eye) @ (centre - eye).to_track_quat('-Z', 'Y').to_matrix().to_4x4()
    scene.camera = obj
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(out))
    print(f"dragon: {summary.line()}")


main()
