"""Step 2 of the 4.3-to-5.2 test (run in Blender 5.2): the file cross_make_motion_file.py saved in
4.3 opens with its motions whole (the same listing), and re-baking them gives the keys 4.3 baked
(to rounding: another compiler built the core there), then the same keys bit for bit each time."""

import json
import os

import bpy
import numpy as np

import blender_util as U


def test_a_file_saved_in_4_3_opens_and_rebakes_in_5_2():
    path = os.environ["STS_CROSS_FILE"]
    with open(path + ".json") as f:
        made = json.load(f)
    bpy.ops.wm.open_mainfile(filepath=path)
    operations = U.addon("operations")
    assert operations.listing() == made["motions"]
    (walk,) = [m for m in made["motions"] if m["motion"] == "walk"]
    assert [layer["kind"] for layer in walk["layers"]] == ["base", "oversketch"]
    assert [(k["frame"], k["relative"]) for k in walk["layers"][1]["keys"]] == [(15, False), (30, True)]
    store = U.addon("store")
    (m,) = store.read(bpy.data.objects["Rig"])
    assert m.layers[1].keys[1].reference is not None  # the relative key's reference, taken in 4.3
    arms = [bpy.data.objects["Rig"], bpy.data.objects["Other"]]
    for arm in arms:
        arm.animation_data_clear()
    operations.rebake_all(bpy.context, arms)
    first = {arm.name: U.all_keys(arm) for arm in arms}
    for arm in arms:
        expected = made["keys"][arm.name]
        got = {f"{p}[{i}]": v for (p, i), v in first[arm.name].items()}
        assert got.keys() == expected.keys()
        for key, value in expected.items():
            np.testing.assert_allclose(got[key], np.array(value), atol=1e-6, err_msg=key)
    operations.rebake_all(bpy.context, arms)
    for arm in arms:
        again = U.all_keys(arm)
        for key, value in first[arm.name].items():
            np.testing.assert_array_equal(again[key], value)
