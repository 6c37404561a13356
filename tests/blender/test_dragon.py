"""The dragon (issue 13, point 6): every refinement of a motion at once, in one bake, on Rigify's Bird
metarig (scaled up 20 times), in real Blender through the installed extension.

The motion "Flight": the body line from the tail's tip (`spine`) through the hips to the neck's
base (`spine.006`), flying along one space-time curve (a stroke seen by the orthographic side
camera from +X), with a wave travelling through it, a twist of three cans, and the left wing
(`Wing.L`..`Wing.002.L`) as a secondary line drawn through a front camera, following the body and
looping every P frames, mirrored onto the right wing. Checked on Blender's evaluation of the one
bake, each refinement against the same bake with that layer muted:
- wave: each body segment's angle in the side view is the unwaved one's plus the wave's chord
  angle over its window at that phase (1e-3 rad);
- twist: the body's joints where the untwisted bake puts them (1e-6 of its size), each bone rolled
  about its own axis by the cans' interpolated twist (1e-4 rad);
- wings: at each of their keys the left wing lies on its stroke as the front camera sees it (1e-3
  of its length), it repeats every P frames in its shoulder's frame, the right wing is its mirror
  image at every frame, and the body's keys are the same, bit for bit, as without the wings;
- and baking everything again gives the same keys bit for bit.

Spaces: _as armature space, world (y, z) the side camera's view plane, world (x, z) the front's.
"""

import math

import bpy
import numpy as np

import blender_util as U
import rig_util as R
from sketch_util import arc, distance_to_polyline, draw, ops
from test_twist import roll_between, twist_at
from test_wave import expected_offsets, sine, wrapped

FIRST, LAST = 1, 49
FRAMES = list(range(FIRST, LAST + 1))
PERIOD, WING_KEYS = 12.0, (1, 5, 9)
SCALE = 20.0
MOTION, BODY = "Flight", ("spine", "spine.006")
WING = ["Wing.L", "Wing.001.L", "Wing.002.L"]
CANS = [(0.0, 1, 0.0), (1.0, 1, 40.0), (0.5, LAST, -30.0)]
CYCLES = 2.0
WAVE_Z = 5.5  # (the wave stroke is drawn above the flight, in the side camera's frame)
FLAP = (0.5, 0.0, -0.45)  # per wing key: the wing's angle from the shoulder's direction, front view (radians)


def front_camera():
    return U.add_camera("Front", orthographic=True, location=(0.0, -40.0, 0.0), rotation=(math.pi / 2, 0.0, 0.0),
                        ortho_scale=30.0)


def turn(phi):
    return np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])


def shoulder_xz(scene, rig, frame):
    """The wing's root (Wing.L's head) and its shoulder's direction angle in the front view (x, z)."""
    scene.frame_set(frame)
    m, p = rig.matrix_world, rig.pose.bones
    head, tail = (np.array(m @ v)[[0, 2]] for v in (p["shoulder.L"].head, p["shoulder.L"].tail))
    d = tail - head
    return np.array(m @ p["Wing.L"].head)[[0, 2]], math.atan2(d[1], d[0])


def wing_length(rig):
    return SCALE * sum(rig.data.bones[b].length for b in WING)


def dragon():
    """The scene, the rig, and the left wing's key lines (frame, world points), after one bake of
    every layer."""
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = FIRST, LAST
    rig = R.add_metarig("bird", scale=(SCALE, SCALE, SCALE))
    rig.name = "Rig"
    U.add_camera(orthographic=True, location=(40.0, 0.0, 0.0), ortho_scale=24.0)
    front_camera()
    scene.camera = bpy.data.objects["Camera"]
    U.add_stroke("Stroke", arc(top=4.0, bend=0.03, half=9.0)[::-1])  # (the bird faces -y: it flies that way)
    U.bake(stroke="Stroke", armature="Rig", from_bone=BODY[0], to_bone=BODY[1], motion=MOTION, behavior="path",
           timing="arc")
    draw("Sketch", "Wave", FIRST, sine(height=0.5, z=WAVE_Z))
    ops().add_wave(bpy.context, rig, MOTION, "Sketch", "Wave", FIRST, cycles=CYCLES)
    ops().add_twist(bpy.context, rig, MOTION, CANS)
    # The wing's key lines, drawn where the wing is at their frames (the body flies meanwhile),
    # each at its angle from the shoulder, in the front view.
    keys = []
    for frame, angle in zip(WING_KEYS, FLAP):
        root, phi = shoulder_xz(scene, rig, frame)
        s = np.linspace(0.0, wing_length(rig), 15)
        xz = root + np.column_stack([np.cos(phi + angle - 1.2) * s, np.sin(phi + angle - 1.2) * s])
        line = np.column_stack([xz[:, 0], np.full(len(s), -5.0), xz[:, 1]])
        draw("Wings", "Flap", frame, line)
        keys.append((frame, xz))
    ops().add_secondary(bpy.context, rig, MOTION, WING[0], WING[-1], "Wings", "Flap", camera="Front", loop=PERIOD,
                        mirror=True, follow_body=True)
    return scene, rig, keys


def evaluated(scene, rig, names):
    """Per frame, each bone's world matrix (Blender's evaluation): {name: F x 4 x 4}."""
    m = np.array(rig.matrix_world, dtype=np.float64)
    out = {n: [] for n in names}
    for f in FRAMES:
        scene.frame_set(f)
        for n in names:
            out[n].append(m @ np.array(rig.pose.bones[n].matrix, dtype=np.float64))
    return {n: np.array(v) for n, v in out.items()}


def body_line(summary):
    """The body line's bones in line order, and its joints as (bone, end)."""
    return list(summary.chain), [tuple(j) for j in summary.joint_bones]


def joints_ws(poses, rig, joints):
    out = []
    for bone, end in joints:
        point = np.array([0.0, rig.data.bones[bone].length if end == "tail" else 0.0, 0.0, 1.0])
        out.append((poses[bone] @ point)[:, :3])
    return np.stack(out, axis=1)  # F x J x 3


def muted(rig, layer, mute):
    return ops().edit_layer(bpy.context, rig, MOTION, layer, mute=mute)


def test_the_dragon_flies_waves_twists_and_flaps_in_one_bake():
    scene, rig, keys = dragon()
    summary = ops().rebake_all(bpy.context, [rig])[0]
    bones, joints = body_line(summary)
    names = sorted(set(bones) | set(WING) | {b.replace(".L", ".R") for b in WING} | {"shoulder.L"})
    everything = evaluated(scene, rig, names)
    all_keys = R.key_snapshot(rig)
    layers = {layer.kind: layer.name for layer in U.addon("store").read_motion(rig, MOTION).layers}

    # The wave: against the same bake without it.
    muted(rig, layers["wave"], True)
    unwaved = evaluated(scene, rig, bones)
    muted(rig, layers["wave"], False)
    lengths = np.array([rig.data.bones[b].length for b in bones])
    s = np.concatenate([[0.0], np.cumsum(lengths)]) / lengths.sum()

    def angles(poses):
        p = joints_ws(poses, rig, joints)[:, :, 1:]
        d = np.diff(p, axis=1)
        return np.arctan2(d[..., 1], d[..., 0])
    offsets = wrapped(angles(everything) - angles(unwaved))
    t = (np.array(FRAMES, dtype=float) - FIRST) / (LAST - FIRST)
    want = np.array([expected_offsets(sine(height=0.5, z=WAVE_Z), s, tk, CYCLES, body=SCALE * lengths.sum())
                     for tk in t])
    assert np.abs(wrapped(offsets - want)).max() < 1e-3, np.abs(wrapped(offsets - want)).max()
    assert np.abs(want).max() > 0.2  # (the wave is there)

    # The twist: against the same bake without it.
    muted(rig, layers["twist"], True)
    untwisted = evaluated(scene, rig, bones)
    muted(rig, layers["twist"], False)
    size = SCALE * lengths.sum()
    assert np.abs(joints_ws(everything, rig, joints) - joints_ws(untwisted, rig, joints)).max() < 1e-6 * size
    middles = 0.5 * (s[:-1] + s[1:])
    for k, bone in enumerate(bones):
        angle, off_axis = roll_between(untwisted[bone], everything[bone])
        along = np.einsum("fi,fi->f", everything[bone][:, :3, 1],
                          joints_ws(everything, rig, joints)[:, k + 1] - joints_ws(everything, rig, joints)[:, k])
        sign = np.sign(along)  # (a bone running against the line turns the other way about its own axis)
        want_roll = sign * np.array([twist_at(CANS, middles[k], f) for f in FRAMES])
        assert off_axis < 1e-5, bone
        assert np.abs(wrapped(angle - want_roll)).max() < 1e-4, (bone, np.abs(wrapped(angle - want_roll)).max())

    # The wings: on their strokes at their keys (front view), repeating in the shoulder's frame,
    # mirrored, and leaving the body's keys alone.
    wing_joints = joints_ws(everything, rig, [(b, "head") for b in WING] + [(WING[-1], "tail")])
    for frame, xz in keys:
        got = wing_joints[frame - FIRST][:, [0, 2]]
        assert distance_to_polyline(got, xz).max() < 1e-3 * wing_length(rig), frame
    shoulder = [shoulder_xz(scene, rig, f)[1] for f in FRAMES]
    shape = np.array([(w[:, [0, 2]] - w[0, [0, 2]]) @ turn(phi) for w, phi in zip(wing_joints, shoulder)])
    p = int(PERIOD)
    np.testing.assert_allclose(shape[:-p], shape[p:], atol=2e-3 * wing_length(rig))
    # The right wing: the left one's own channels mirrored across the armature's X axis (its body,
    # twisted, is not symmetric: the mirror is in the wings' own channels).
    signs = {"rotation_quaternion": (1, 1, -1, -1), "location": (-1, 1, 1), "scale": (1, 1, 1)}
    curves = {(fc.data_path, fc.array_index): fc for fc in R.fcurves(rig)}
    mirrored = 0
    for (path, index), fc in curves.items():
        bone, prop = R.bone_of(path), path.rsplit(".", 1)[1]
        if bone not in WING or prop not in signs:
            continue
        other = curves[(path.replace(bone, bone.replace(".L", ".R")), index)]
        left = np.array([fc.evaluate(f) for f in FRAMES])
        right = np.array([other.evaluate(f) for f in FRAMES])
        np.testing.assert_allclose(right, signs[prop][index] * left, atol=1e-6, err_msg=path)
        mirrored += 1
    assert mirrored >= 3 * 7
    body_keys = {c: v for c, v in all_keys.items() if R.bone_of(c[0]) in bones}
    muted(rig, layers["secondary"], True)
    without = {c: v for c, v in R.key_snapshot(rig).items() if R.bone_of(c[0]) in bones}
    assert without.keys() == body_keys.keys()
    for c in body_keys:
        for prop in R.KEY_FLOATS:
            np.testing.assert_array_equal(without[c][prop], body_keys[c][prop], err_msg=str(c))
    muted(rig, layers["secondary"], False)

    # Everything baked again: the same keys, bit for bit.
    ops().rebake_all(bpy.context, [rig])
    again = R.key_snapshot(rig)
    assert again.keys() == all_keys.keys()
    for c in all_keys:
        for prop in R.KEY_FLOATS:
            np.testing.assert_array_equal(again[c][prop], all_keys[c][prop], err_msg=str(c))
