"""Motions headless (issue 10, point 7): every command on stored motions run as a render farm runs
it, `blender -b shot.blend --command spacetime_sketch ...` in a separate Blender using the installed
extension; the results opened here and measured on Blender's own evaluation of the rig.

Each command saves in place or to --output, prints one line, and on bad input prints one line
naming the problem (the motion and layer where there is one), exits 1 and writes nothing."""

import json
import os

import bpy
import numpy as np
import pytest

import blender_util as U
from sketch_util import (CHAIN, HEADS, MOTION, arc, assert_on_stroke, assert_same_keys, draw, frames_differing, hump,
                         key_lines, near_curve_key, off_stroke, ops)

run, digest = U.run_command, U.digest
FRAMES = (1, 40)
OVER = hump()                                 # drawn at frame 20 on Sketch / Over
LATER = hump(y0=1.0, y1=5.2, z=0.5)           # drawn later at frame 32 on Sketch / Over
SECOND = hump(height=-1.0, z=3.5)             # at frame 20 on Sketch / Second
NEAR_CURVE = near_curve_key()                 # at frame 5 on Sketch / Near


def save(name):
    path = os.path.join(U.tmp_dir(), f"{name}-{os.getpid()}-{len(os.listdir(U.tmp_dir()))}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    return path


def build_shot(key=False):
    """The arc (Stroke / Lines), keys to over-sketch with (Sketch / Over, Second and Near: every
    keyframe of a layer the motion over-sketches on is a key), key lines (Keys / Lines), a 4-bone rig
    with its motion baked, and a 3-bone rig to copy it to. key: the stroke at frame 20 of Sketch /
    Over is a key already."""
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = FRAMES
    U.add_camera(orthographic=True)
    U.add_stroke("Stroke", arc())
    draw("Sketch", "Over", 20, OVER)
    draw("Sketch", "Second", 20, SECOND)
    draw("Sketch", "Near", 5, NEAR_CURVE)
    for frame, line in zip((1, 20, 40), key_lines()):
        draw("Keys", "Lines", frame, line)
    arm = U.add_chain("Rig", HEADS)
    U.add_chain("Rig2", [(0, 0, 0), (0, 1.5, 0), (0, 2.5, 0), (0, 3.5, 0)], location=(0, 0, -2))
    for bone, name in zip(bpy.data.objects["Rig2"].data.bones, ("c0", "c1", "c2")):
        bone.name = name
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3")
    if key:
        ops().add_key(bpy.context, arm, MOTION, "Sketch", "Over", 20)
    return save("motions")


@pytest.fixture
def shot():
    return build_shot()


@pytest.fixture
def keyed():
    return build_shot(key=True)


def ok(r):
    """The one line a command prints when it went through."""
    assert r.returncode == 0, (r.stdout, r.stderr)
    lines = [line for line in r.stdout.splitlines() if line.startswith("spacetime_sketch:")]
    assert len(lines) == 1, r.stdout
    return lines[0]


def listed(path):
    """What `list --json` lists of the file (read here: test_list_json_matches_the_motions runs the
    command itself)."""
    bpy.ops.wm.open_mainfile(filepath=path)
    return json.loads(json.dumps(ops().listing()))


def listed_headless(path):
    r = run(path, "list", "--json")
    assert r.returncode == 0, r.stderr
    start = r.stdout.index('{\n  "motions"')
    return json.JSONDecoder().raw_decode(r.stdout[start:])[0]["motions"]


def opened(path):
    bpy.ops.wm.open_mainfile(filepath=path)
    return bpy.context.scene, bpy.data.objects["Camera"], bpy.data.objects["Rig"]


def keys_of(path, obj="Rig"):
    bpy.ops.wm.open_mainfile(filepath=path)
    return U.all_keys(bpy.data.objects[obj])


def motion_item(motions, armature="Rig", name=MOTION):
    (m,) = [m for m in motions if m["armature"] == armature and m["motion"] == name]
    return m


# --- --help ---------------------------------------------------------------------------------------------

COMMAND_OPTIONS = {
    "bake": ["--stroke", "--armature", "--chain", "--motion", "--replace", "--key-span", "--output"],
    "rebake": ["--armature", "--motion", "--all", "--output"],
    "add-key": ["--armature", "--motion", "--stroke", "--layer", "--frame", "--interval", "--time", "--relative",
                "--output"],
    "copy-motion": ["--armature", "--motion", "--to-armature", "--chain", "--name", "--share-strokes", "--replace",
                    "--output"],
    "list": ["--json"],
    "layer": ["--armature", "--motion", "--layer", "--mute", "--unmute", "--rename", "--move", "--remove",
              "--no-bake", "--output"],
    "set-base": ["--armature", "--motion", "--stroke", "--layer", "--frame", "--lines", "--no-bake", "--output"],
    "set": ["--armature", "--motion", "--camera", "--frames", "--range", "--start", "--timing", "--key-span",
            "--no-bake", "--output"],
    "remove-motion": ["--armature", "--motion", "--output"],
}


@pytest.mark.parametrize("command", sorted(COMMAND_OPTIONS))
def test_each_command_has_help_naming_its_options(command, capsys):
    assert U.addon("cli").run([command, "--help"]) == 0  # the registered command's own function
    out = capsys.readouterr().out
    assert out.startswith(f"usage: blender -b shot.blend --command spacetime_sketch {command}"), out
    for option in COMMAND_OPTIONS[command]:
        assert option in out, (command, option)


def test_help_headless_writes_nothing(shot):
    before = digest(shot)
    r = run(shot, "add-key", "--help")
    assert r.returncode == 0, r.stderr
    assert "--interval A:B" in r.stdout and "--relative" in r.stdout
    assert digest(shot) == before


# --- add-key -------------------------------------------------------------------------------------------

def test_add_key_with_interval_and_relative_as_the_operation_does(shot):
    out = shot + ".keyed.blend"
    before = digest(shot)
    line = ok(run(shot, "add-key", "--armature", "Rig", "--motion", MOTION, "--stroke", "Sketch", "--layer", "Over",
                  "--frame", "20", "--interval", "14:27", "--relative", "--output", out))
    assert "over-sketched key at frame 20" in line and out in line, line
    assert digest(shot) == before  # --output: the shot stays as it was
    m = motion_item(listed(out))
    assert [(x["name"], x["kind"]) for x in m["layers"]] == [("Base", "base"), ("Over", "oversketch")]
    assert m["layers"][1]["stroke"] == "Sketch" and m["layers"][1]["gp_layer"] == "Over"
    assert m["layers"][1]["keys"] == [{"frame": 20, "interval": [14, 27], "time": "frame", "relative": True}]
    headless = keys_of(out)
    scene, cam, arm = opened(out)
    assert_on_stroke(scene, cam, arm, 20, OVER)
    # The same key added here gives the same keys, bit for bit.
    scene, cam, arm = opened(shot)
    ops().add_key(bpy.context, arm, MOTION, "Sketch", "Over", 20, interval=(14, 27), relative=True)
    assert_same_keys(U.all_keys(arm), headless)
    # A second key drawn on the layer, added in place with the default interval.
    bpy.ops.wm.open_mainfile(filepath=out)
    draw("Sketch", "Over", 32, LATER)
    bpy.ops.wm.save_mainfile()
    ok(run(out, "add-key", "--armature", "Rig", "--motion", MOTION, "--stroke", "Sketch", "--layer", "Over",
           "--frame", "32"))
    m = motion_item(listed(out))
    assert m["layers"][1]["keys"][1] == {"frame": 32, "interval": "neighbours", "time": "frame", "relative": False}
    scene, cam, arm = opened(out)
    assert_on_stroke(scene, cam, arm, 32, LATER)
    assert_on_stroke(scene, cam, arm, 20, OVER)
    # The key at 20 given other settings: refused without --replace (nothing written), taken with it.
    before = digest(out)
    r = run(out, "add-key", "--armature", "Rig", "--motion", MOTION, "--stroke", "Sketch", "--layer", "Over",
            "--frame", "20", "--interval", "16:25")
    assert r.returncode == 1 and "already has a key at frame 20" in r.stderr and digest(out) == before, r.stderr
    ok(run(out, "add-key", "--armature", "Rig", "--motion", MOTION, "--stroke", "Sketch", "--layer", "Over",
           "--frame", "20", "--interval", "16:25", "--replace"))
    m = motion_item(listed(out))
    assert m["layers"][1]["keys"][0] == {"frame": 20, "interval": [16, 25], "time": "frame", "relative": False}
    scene, cam, arm = opened(out)
    assert_on_stroke(scene, cam, arm, 20, OVER)


def test_add_key_timed_by_the_curve_on_the_active_layer(shot):
    bpy.ops.wm.open_mainfile(filepath=shot)
    sketch = bpy.data.objects["Sketch"]
    sketch.data.layers.active = sketch.data.layers["Near"]
    bpy.ops.wm.save_mainfile()
    line = ok(run(shot, "add-key", "--armature", "Rig", "--motion", MOTION, "--stroke", "Sketch", "--frame", "5",
                  "--time", "curve"))  # no --layer: the active one
    m = motion_item(listed(shot))
    assert m["layers"][1]["gp_layer"] == "Near"
    assert m["layers"][1]["keys"] == [{"frame": 5, "interval": "neighbours", "time": "curve", "relative": False}]
    frame = float(line.split("over-sketched key at frame ")[1].split(";")[0].split(",")[0])
    assert frame > 20, line  # where the body passes the curve's point nearest to it, not frame 5
    scene, cam, arm = opened(shot)
    near, matched = off_stroke(scene, cam, arm, int(round(frame)), NEAR_CURVE)
    assert near < 0.01 and matched < 0.01, (near, matched)


# --- list ----------------------------------------------------------------------------------------------

def test_list_json_matches_the_motions(keyed):
    scene, cam, arm = opened(keyed)
    draw("Sketch", "Over", 30, hump(y0=1.0, y1=5.2, z=0.5))
    ops().add_key(bpy.context, arm, MOTION, "Sketch", "Over", 30, interval=(24, 37.5), relative=True)
    ops().add_key(bpy.context, arm, MOTION, "Sketch", "Near", 5, time="curve")
    ops().edit_layer(bpy.context, arm, MOTION, "Near", mute=True)
    ops().set_settings(bpy.context, arm, MOTION, frames=(1, 38), key_span=6.0, stretch=0.5)
    bpy.ops.wm.save_mainfile()
    (m,) = listed_headless(keyed)
    motion = U.addon("store").read_motion(arm, MOTION)
    assert (m["armature"], m["motion"], m["from"], m["to"], m["camera"], m["range"], m["frames"]) == (
        "Rig", MOTION, "b0", "b3", None, "custom", [1, 38])
    assert m["settings"]["key_span"] == motion.settings.key_span == 6.0
    assert m["settings"]["stretch"] == motion.settings.stretch == 0.5 and m["settings"]["timing"] == "pen"
    assert m["layers"] == [
        {"name": "Base", "kind": "base", "stroke": "Stroke", "gp_layer": "Lines", "mute": False, "frame": 1},
        {"name": "Over", "kind": "oversketch", "stroke": "Sketch", "gp_layer": "Over", "mute": False,
         "keys": [{"frame": 20, "interval": "neighbours", "time": "frame", "relative": False},
                  {"frame": 30, "interval": [24, 37.5], "time": "frame", "relative": True}]},
        {"name": "Near", "kind": "oversketch", "stroke": "Sketch", "gp_layer": "Near", "mute": True,
         "keys": [{"frame": 5, "interval": "neighbours", "time": "curve", "relative": False}]}]
    assert [m] == json.loads(json.dumps(ops().listing()))
    # In words: a line per motion, its settings, and one per layer.
    r = run(keyed, "list")
    assert r.returncode == 0, r.stderr
    text = r.stdout
    assert "Rig: motion 'b0-b3', b0 to b3" in text and "frames 1-38" in text and "key_span=6.0" in text
    assert "1. Over [oversketch] on Sketch / Over: keys at 20, 30 relative" in text, text
    assert "2. Near [oversketch] on Sketch / Near (muted): keys at 5 curve-timed" in text, text


# --- rebake --------------------------------------------------------------------------------------------

def test_rebake_one_motion_or_all_from_redrawn_strokes(keyed):
    before = keys_of(keyed)
    bpy.ops.wm.open_mainfile(filepath=keyed)
    draw("Stroke", "Lines", 1, arc(top=4.0, bend=0.12))  # the base redrawn
    draw("Sketch", "Over", 20, hump(height=1.8))          # and the key
    bpy.ops.wm.save_mainfile()
    redrawn = digest(keyed)
    one, every = keyed + ".one.blend", keyed + ".all.blend"
    line = ok(run(keyed, "rebake", "--armature", "Rig", "--motion", MOTION, "--output", one))
    assert "baked motion 'b0-b3'" in line
    r = run(keyed, "rebake", "--armature", "Rig", "--all", "--output", every)
    line = ok(r)
    assert line.startswith("spacetime_sketch: baked 1 motion of 'Rig'; saved"), line
    # One line per motion after it.
    assert sum(x.startswith(f"  baked motion '{MOTION}': 4 bones") for x in r.stdout.splitlines()) == 1, r.stdout
    assert digest(keyed) == redrawn
    headless = keys_of(one)
    assert frames_differing(headless, before) == set(range(FRAMES[0], FRAMES[1] + 1))
    assert_same_keys(keys_of(every), headless)
    scene, cam, arm = opened(keyed)
    ops().rebake(bpy.context, arm, MOTION)
    assert_same_keys(U.all_keys(arm), headless)
    assert_on_stroke(scene, cam, arm, 20, hump(height=1.8))


# --- layer ---------------------------------------------------------------------------------------------

def layer(path, name, *words):
    return run(path, "layer", "--armature", "Rig", "--motion", MOTION, "--layer", name, *words)


def layers_of(path):
    return [(x["name"], x["mute"]) for x in motion_item(listed(path))["layers"]]


def test_layer_mute_unmute_rename_move_remove(shot, keyed):
    base_only, one_layer = keys_of(shot), keys_of(keyed)
    assert frames_differing(base_only, one_layer)
    ok(layer(keyed, "Over", "--mute", "--rename", "Top"))
    assert layers_of(keyed) == [("Base", False), ("Top", True)]
    assert_same_keys(keys_of(keyed), base_only)  # muted: what the stack gives without it
    ok(layer(keyed, "Top", "--unmute"))
    assert_same_keys(keys_of(keyed), one_layer)
    ok(run(keyed, "add-key", "--armature", "Rig", "--motion", MOTION, "--stroke", "Sketch", "--layer", "Second",
           "--frame", "20"))
    assert layers_of(keyed) == [("Base", False), ("Top", False), ("Second", False)]
    assert_on_stroke(*opened(keyed), 20, SECOND)  # the upper layer wins
    ok(layer(keyed, "Second", "--move", "1"))
    assert layers_of(keyed) == [("Base", False), ("Second", False), ("Top", False)]
    assert_on_stroke(*opened(keyed), 20, OVER)
    # --no-bake: the motion changes, its keys wait for the next bake.
    line = ok(layer(keyed, "Top", "--remove", "--no-bake"))
    assert "not baked" in line, line
    assert layers_of(keyed) == [("Base", False), ("Second", False)]
    assert_on_stroke(*opened(keyed), 20, OVER)
    # Removing the other one bakes what is left: the base alone, exactly.
    ok(layer(keyed, "Second", "--remove"))
    assert layers_of(keyed) == [("Base", False)]
    assert_same_keys(keys_of(keyed), base_only)


# --- set-base, set ----------------------------------------------------------------------------------------

def test_set_base_to_key_lines_and_back_to_a_curve(keyed):
    line = ok(run(keyed, "set-base", "--armature", "Rig", "--motion", MOTION, "--stroke", "Keys", "--layer", "Lines",
                  "--lines", "keys"))
    assert "replaced the base of motion 'b0-b3'" in line
    m = motion_item(listed(keyed))
    assert (m["layers"][0]["stroke"], m["settings"]["lines"], [x["name"] for x in m["layers"]]) == (
        "Keys", "keys", ["Base", "Over"])
    scene, cam, arm = opened(keyed)
    assert_on_stroke(scene, cam, arm, 1, key_lines()[0])
    assert_on_stroke(scene, cam, arm, 40, key_lines()[2])
    assert_on_stroke(scene, cam, arm, 20, OVER)  # the key took the place of the key line at its frame
    # Back to the arc, --no-bake: the keys stay until a rebake, which gives the first bake again.
    keyed_lines = U.all_keys(arm)
    ok(run(keyed, "set-base", "--armature", "Rig", "--motion", MOTION, "--stroke", "Stroke", "--layer", "Lines",
           "--frame", "1", "--lines", "auto", "--no-bake"))
    assert_same_keys(keys_of(keyed), keyed_lines)
    ok(run(keyed, "rebake", "--all"))
    assert_on_stroke(*opened(keyed), 20, OVER)
    assert motion_item(listed(keyed))["layers"][0]["stroke"] == "Stroke"


def test_set_timing_arc_rebakes_with_it(keyed):
    line = ok(run(keyed, "set", "--armature", "Rig", "--motion", MOTION, "--timing", "arc", "--key-span", "5"))
    assert "changed the settings of motion 'b0-b3'" in line
    m = motion_item(listed(keyed))
    assert m["settings"]["timing"] == "arc" and m["settings"]["key_span"] == 5.0
    assert m["settings"]["behavior"] == "auto" and m["settings"]["stretch"] == 1.0  # the others as they were
    headless = keys_of(keyed)
    build_path = build_shot(key=True)
    scene, cam, arm = opened(build_path)
    ops().set_settings(bpy.context, arm, MOTION, timing="arc", key_span=5.0)
    assert_same_keys(U.all_keys(arm), headless)
    # Arc-length timing: the body keeps its length along the arc, away from the key.
    rest = np.array([arm.data.bones[n].length for n in CHAIN])
    for frame in (1, 8, 30, 40):
        np.testing.assert_allclose(U.bone_lengths_ws(scene, arm, CHAIN, frame), rest, rtol=0.02)


# --- remove-motion, copy-motion ------------------------------------------------------------------------------

def test_remove_motion_keeps_its_keys(keyed):
    baked = keys_of(keyed)
    line = ok(run(keyed, "remove-motion", "--armature", "Rig", "--motion", MOTION))
    assert "removed motion 'b0-b3'" in line
    assert listed(keyed) == []
    assert_same_keys(keys_of(keyed), baked)
    before = digest(keyed)
    r = run(keyed, "rebake", "--all")
    assert r.returncode == 1 and "no stored motions" in r.stderr, r.stderr
    assert digest(keyed) == before


def test_copy_motion_to_another_rig_with_its_layers(keyed):
    line = ok(run(keyed, "copy-motion", "--armature", "Rig", "--motion", MOTION, "--to-armature", "Rig2",
                  "--chain", "c0:c2"))
    assert "baked motion 'c0-c2'" in line and "Rig2" in line, line
    motions = listed(keyed)
    copy = motion_item(motions, "Rig2", "c0-c2")
    assert [(x["name"], x["stroke"], x["gp_layer"]) for x in copy["layers"]] == [
        ("Base", "Stroke (c0-c2)", "Lines"), ("Over", "Sketch (c0-c2)", "Over")]
    assert copy["layers"][1]["keys"] == motion_item(motions)["layers"][1]["keys"]
    scene, cam, _ = opened(keyed)
    rig2 = bpy.data.objects["Rig2"]
    joints = U.to_pixels(scene, cam, U.evaluated_joints_ws(scene, rig2, ["c0", "c1", "c2"], 20))
    stroke = U.to_pixels(scene, cam, OVER)
    lengths = np.array([rig2.data.bones[n].length for n in ("c0", "c1", "c2")])
    s = np.concatenate([[0.0], np.cumsum(lengths)]) / lengths.sum()
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(stroke, axis=0), axis=1))])
    want = U.polyline_at(stroke, d / d[-1], s)
    assert np.linalg.norm(joints - want, axis=1).max() < 1e-3 * d[-1]
    # The copy's strokes are its own: the original's are untouched, and redrawing them changes one motion.
    assert bpy.data.objects["Sketch (c0-c2)"].data != bpy.data.objects["Sketch"].data


# --- Bad input: one line, exit 1, nothing written ---------------------------------------------------------

def _remove_object(name):
    def mutate():
        bpy.data.objects.remove(bpy.data.objects[name])
    return mutate


def _gp_layer(change):
    def mutate():
        data = bpy.data.objects["Sketch"].data
        if change == "remove":
            data.layers.remove(data.layers["Over"])
        else:
            data.layers["Over"].name = "Renamed"
    return mutate


def _remove_base_keyframe():
    bpy.data.objects["Stroke"].data.layers["Lines"].frames.remove(1)


def _slide_key_out():
    bpy.data.objects["Sketch"].data.layers["Over"].frames.move(20, 45)


def _draw_at(frame):
    def mutate():
        draw("Sketch", "Over", frame, OVER)
    return mutate


def _a_curve_timed_key_and_its_copy():
    ops().add_key(bpy.context, bpy.data.objects["Rig"], MOTION, "Sketch", "Near", 5, time="curve")
    draw("Sketch", "Near", 9, NEAR_CURVE)


def _newer_version():
    bpy.data.objects["Rig"].spacetime_sketch.version = 99


REBAKE = ["rebake", "--armature", "Rig", "--motion", MOTION]
ADD_KEY = ["add-key", "--armature", "Rig", "--motion", MOTION, "--stroke", "Sketch", "--layer", "Over"]
OUT, IN_PLACE = True, False


@pytest.mark.parametrize("mutate, args, output, words", [
    (_remove_object("Sketch"), REBAKE, OUT, ["'Sketch'", "layer 'Over' of motion 'b0-b3'", "deleted"]),
    (_gp_layer("remove"), REBAKE, IN_PLACE, ["layer 'Over' of motion 'b0-b3'", "Grease Pencil layer 'Over' of 'Sketch'",
                                             "gone"]),
    (_gp_layer("rename"), ["rebake", "--all"], OUT, ["layer 'Over' of motion 'b0-b3'", "'Over' of 'Sketch'",
                                                    "'Renamed'"]),
    (_remove_base_keyframe, REBAKE, IN_PLACE, ["base of motion 'b0-b3'", "frame 1 of layer 'Lines' of 'Stroke'",
                                               "gone"]),
    (_slide_key_out, REBAKE, OUT, ["key at frame 45 of layer 'Over' of motion 'b0-b3'",
                                   "outside the motion's frames 1-40"]),
    (_draw_at(45), ADD_KEY + ["--frame", "45"], IN_PLACE, ["frame 45", "motion 'b0-b3'", "frames 1-40"]),
    (None, ["set", "--armature", "Rig", "--motion", MOTION, "--frames", "1:15"], OUT,
     ["key at frame 20 of layer 'Over' of motion 'b0-b3'", "outside the motion's frames 1-15"]),
    (_draw_at(30), ADD_KEY + ["--frame", "30", "--interval", "31:35"], OUT,
     ["interval 31:35 does not hold its key at frame 30"]),
    (None, ADD_KEY + ["--frame", "20"], OUT, ["layer 'Over' of motion 'b0-b3' already has a key at frame 20"]),
    (None, ADD_KEY + ["--frame", "33"], IN_PLACE, ["layer 'Over' of 'Sketch' has no stroke at frame 33"]),
    (None, ["add-key", "--armature", "Rig", "--motion", MOTION, "--stroke", "Stroke", "--frame", "1"], IN_PLACE,
     ["motion 'b0-b3' reads the Grease Pencil layer 'Lines' of 'Stroke', as the motion's base does"]),
    (_a_curve_timed_key_and_its_copy, ["add-key", "--armature", "Rig", "--motion", MOTION, "--stroke", "Sketch",
                                       "--layer", "Near", "--frame", "9", "--time", "curve"], OUT,
     ["the keys at frames 5 and 9 of layer 'Near' of motion 'b0-b3' are at one time"]),
    (None, ["bake", "--stroke", "Keys", "--armature", "Rig", "--chain", "b1:b2", "--motion", MOTION], OUT,
     ["already has a motion named 'b0-b3'", "--replace"]),
    (_newer_version, REBAKE, IN_PLACE, ["'Rig'", "newer Space-Time Sketch", "data version 99"]),
    (_newer_version, ["list"], IN_PLACE, ["'Rig'", "newer Space-Time Sketch", "data version 99"]),
    (_newer_version, ADD_KEY + ["--frame", "20"], OUT, ["'Rig'", "newer Space-Time Sketch"]),
    (None, ["layer", "--armature", "Rig", "--motion", MOTION, "--layer", "Nope", "--mute"], OUT,
     ["motion 'b0-b3' has no layer named 'Nope'"]),
    (None, ["layer", "--armature", "Rig", "--motion", MOTION, "--layer", "Base", "--mute"], IN_PLACE,
     ["'Base' is motion 'b0-b3''s base"]),
], ids=["object-deleted", "gp-layer-deleted", "gp-layer-renamed", "base-keyframe-deleted", "key-slid-out",
        "key-outside-range", "range-without-key", "interval-without-key", "two-keys-one-frame", "no-stroke-there",
        "key-on-the-base-layer", "two-keys-one-time",
        "motion-name-exists", "newer-version-rebake", "newer-version-list", "newer-version-add-key",
        "no-such-layer", "base-muted"])
def test_bad_input_is_one_line_naming_it_and_writes_nothing(keyed, mutate, args, output, words):
    if mutate is not None:
        bpy.ops.wm.open_mainfile(filepath=keyed)
        mutate()
        bpy.ops.wm.save_mainfile()
    before = digest(keyed)
    out = keyed + ".out.blend"
    r = run(keyed, *args, *(["--output", out] if output else []))
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    errors = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(errors) == 1 and errors[0].startswith("spacetime_sketch: error: "), r.stderr
    for word in words:
        assert word in errors[0], (word, errors[0])
    assert digest(keyed) == before and not os.path.exists(out)


def test_a_renamed_grease_pencil_object_is_followed(keyed):
    """The layers refer to their objects, not to names: a rename is no damage."""
    baked = keys_of(keyed)
    bpy.ops.wm.open_mainfile(filepath=keyed)
    bpy.data.objects["Sketch"].name = "Sketch renamed"
    bpy.data.objects["Stroke"].name = "Stroke renamed"
    bpy.ops.wm.save_mainfile()
    ok(run(keyed, "rebake", "--all"))
    m = motion_item(listed(keyed))
    assert [x["stroke"] for x in m["layers"]] == ["Stroke renamed", "Sketch renamed"]
    assert_same_keys(keys_of(keyed), baked)
