"""Step 1 of the 4.3-to-5.2 test (run in Blender 4.3): a file with stored motions (two armatures, an
over-sketch layer with an absolute and a relative key, sparse keys on one), baked and saved at
$STS_CROSS_FILE, its keys written beside it as JSON. cross_read_motion_file.py opens it in 5.2."""

import json
import os

import bpy
import numpy as np

import blender_util as U


def add_key_stroke(gp, layer_name, frame, points):
    layer = next((x for x in gp.data.layers if x.name == layer_name), None) or gp.data.layers.new(layer_name)
    drawing = layer.frames.new(frame).drawing
    points = np.asarray(points, dtype=np.float32)
    drawing.add_strokes([len(points)])
    drawing.attributes["position"].data.foreach_set("vector", points.ravel())


def test_make_the_file():
    path = os.environ["STS_CROSS_FILE"]
    U.new_scene()
    U.add_camera(orthographic=True)
    n = 40
    y = np.linspace(-7, 7, n)
    gp = U.add_stroke("Stroke", np.column_stack([np.zeros(n), y, 3 - 0.1 * y ** 2]))
    U.add_chain("Rig", [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0)])
    U.add_chain("Other", [(0, 0, 1), (0, 0.8, 1), (0, 1.6, 1)])
    operations = U.addon("operations")
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", frames=(1, 40), motion="walk",
           timing="arc", bone_stretch="volume")
    k = np.linspace(0.0, 1.0, 7)
    add_key_stroke(gp, "Over-sketch", 15, np.column_stack([np.zeros(7), -2.0 + 3.0 * k, 2.0 + np.sin(3 * k)]))
    add_key_stroke(gp, "Over-sketch", 30, np.column_stack([np.zeros(7), 1.0 + 3.0 * k, 1.0 + 0.5 * k]))
    rig = bpy.data.objects["Rig"]
    operations.add_key(bpy.context, rig, "walk", "Stroke", "Over-sketch", 15, interval=(8, 22))
    operations.add_key(bpy.context, rig, "walk", "Stroke", "Over-sketch", 30, relative=True,
                       replace_existing=True)  # taken up as a key by the bake before
    U.bake(stroke="Stroke", armature="Other", from_bone="b0", to_bone="b1", frames=(1, 40), keys="sparse")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    keys = {arm: {f"{p}[{i}]": v.tolist() for (p, i), v in U.all_keys(bpy.data.objects[arm]).items()}
            for arm in ("Rig", "Other")}
    with open(path + ".json", "w") as f:
        json.dump({"keys": keys, "motions": operations.listing()}, f)
