"""Wave curves (issue 13, point 1; paper Sec. 5.2) in real Blender through the installed extension,
measured on Blender's own evaluation of the baked rig.

The scene (sketch_util): an orthographic camera on +X looking at the plane x = 0 (its view plane is
world (y, z)), a chain of four bones 4 long, a motion from one straight key line (a body standing
still at 0.3 rad) or from three bent key lines (a body moving). The wave: a sine drawn in the same
plane, two periods over 8 units, on its own Grease Pencil layer. What is expected is computed here
from the wave stroke alone: at every frame each segment's angle is the base's plus the angle of the
wave's chord over the window at that phase (its window: the body's length over the wave's; the
wave extended periodically by its end-to-end vector), within 1e-3 rad.
"""

import bpy
import numpy as np
import pytest

import blender_util as U
from sketch_util import CHAIN, FIRST, LAST, MOTION, build, draw, joint_s, ops

WAVE_LENGTH, WAVE_HEIGHT, PERIODS = 8.0, 0.7, 2
SEGMENT_TOLERANCE = 1e-3  # radians


def sine(length=WAVE_LENGTH, height=WAVE_HEIGHT, periods=PERIODS, z=6.0, n=241):
    """A wave drawn in the plane x = 0, above the body (where it is drawn does not matter)."""
    y = np.linspace(-4.0, -4.0 + length, n)
    return np.column_stack([np.zeros(n), y, z + height * np.sin(2 * np.pi * periods * (y + 4.0) / length)])


def add_wave(arm, points=None, layer="Wave", frame=FIRST, **settings):
    draw("Sketch", layer, frame, sine() if points is None else points)
    return ops().add_wave(bpy.context, arm, MOTION, "Sketch", layer, frame, **settings)


def segment_angles(scene, arm, frames):
    """Blender's evaluation at each frame: each bone's angle in the view plane (world y, z): F x 4."""
    out = []
    for f in frames:
        scene.frame_set(f)
        m = arm.matrix_world
        joints = np.array([m @ arm.pose.bones[n].head for n in CHAIN] + [m @ arm.pose.bones[CHAIN[-1]].tail])[:, 1:]
        d = np.diff(joints, axis=0)
        out.append(np.arctan2(d[:, 1], d[:, 0]))
    return np.array(out)


def wrapped(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def expected_offsets(points_ws, s, t, cycles, sign=-1.0, body=4.0):
    """The wave's angles for the segments between parameters s at time t (this file's own reading
    of Sec. 5.2: the chord over the window w = b s + sign cycles t of the wave extended periodically;
    b: the body's length, 4 in this file's scenes, over the wave's)."""
    wave = np.asarray(points_ws)[:, 1:]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wave, axis=0), axis=1))])
    b = body / arc[-1]
    end_to_end = wave[-1] - wave[0]

    def at(u):
        turns = np.floor(u)
        return np.column_stack([np.interp((u - turns) * arc[-1], arc, wave[:, i]) for i in (0, 1)]) + turns[:, None] * end_to_end
    p = at(b * np.asarray(s) + sign * cycles * t)
    chord = np.diff(p, axis=0)
    x = end_to_end / np.linalg.norm(end_to_end)
    return np.arctan2(x[0] * chord[:, 1] - x[1] * chord[:, 0], chord @ x)


FRAMES = list(range(FIRST, LAST + 1))


def times():
    return (np.array(FRAMES, dtype=float) - FIRST) / (LAST - FIRST)


@pytest.mark.parametrize("travel", ["head-to-tail", "tail-to-head"])
def test_a_wave_on_a_still_line_adds_its_angles_at_every_frame(travel):
    scene, cam, arm, _ = build(base="still")
    still = segment_angles(scene, arm, FRAMES)
    np.testing.assert_allclose(still, 0.3, atol=1e-6)  # (the line underneath: straight, at 0.3 rad)
    summary = add_wave(arm, cycles=2.0, travel=travel)
    got = segment_angles(scene, arm, FRAMES)
    s = joint_s(arm)
    sign = -1.0 if travel == "head-to-tail" else 1.0
    want = np.array([0.3 + expected_offsets(sine(), s, t, 2.0, sign) for t in times()])
    assert np.abs(wrapped(got - want)).max() < SEGMENT_TOLERANCE, np.abs(wrapped(got - want)).max()
    assert np.ptp(got, axis=0).max() > 0.5  # it really waves
    assert summary.chain == CHAIN


def test_the_wave_is_periodic_with_its_cycles_and_travels_head_to_tail():
    scene, cam, arm, _ = build(base="still")
    add_wave(arm, cycles=2.0)
    angles = segment_angles(scene, arm, FRAMES)
    half = (LAST - FIRST) // 2  # two cycles over the range: one every 20 frames
    np.testing.assert_allclose(angles[:half + 1], angles[half:], atol=1e-5)
    # A crest travels from the From end to the To end: the angle the first bone has, the last one
    # (as long: the same chord of the wave) has later, by the frames the window takes to move from
    # the first bone's middle to the last's.
    s = joint_s(arm)
    middles = 0.5 * (s[:-1] + s[1:])
    b = 4.0 / np.sum(np.linalg.norm(np.diff(sine()[:, 1:], axis=0), axis=1))
    delay = b * (middles[3] - middles[0]) / 2.0 * (LAST - FIRST)  # frames (two cycles over the range)
    later = np.interp(np.array(FRAMES[:20]) + delay, FRAMES, angles[:, 3])
    assert np.abs(wrapped(later - angles[:20, 0])).max() < 0.02  # (within the frames' linear interpolation)


def test_on_a_moving_bent_base_the_waves_offsets_are_the_same():
    scene, cam, arm, _ = build(base="bent keys")
    under = segment_angles(scene, arm, FRAMES)
    add_wave(arm, cycles=1.0)
    got = segment_angles(scene, arm, FRAMES)
    s = joint_s(arm)
    want = np.array([expected_offsets(sine(), s, t, 1.0) for t in times()])
    assert np.abs(wrapped(got - under - want)).max() < SEGMENT_TOLERANCE


def test_on_a_bounce_the_waves_offsets_are_the_same():
    """A base that hops (a space-time curve with cusps: bounces, found by the core), the wave on it:
    each segment's angle is the bounce's plus the wave's chord at that phase."""
    from test_bounce_roll import hops_stroke
    scene, cam, arm, _ = build(base="still")
    bpy.data.objects.remove(bpy.data.objects["Stroke"])
    U.add_stroke("Stroke", hops_stroke(count=2, width=9.0, height=4.0)[0])
    summary = ops().set_base(bpy.context, arm, MOTION, "Stroke", lines="curve")
    assert any(p["behavior"] == "bounce" for p in summary.parts), summary.parts
    under = segment_angles(scene, arm, FRAMES)
    add_wave(arm, cycles=1.0)
    got = segment_angles(scene, arm, FRAMES)
    s = joint_s(arm)
    want = np.array([expected_offsets(sine(), s, t, 1.0) for t in times()])
    assert np.abs(wrapped(got - under - want)).max() < SEGMENT_TOLERANCE


def test_amplitude_interval_and_ease_and_two_waves_add():
    scene, cam, arm, _ = build(base="still")
    add_wave(arm, cycles=2.0, amplitude=0.5, interval=(11, 31), ease=5)
    got = segment_angles(scene, arm, FRAMES)
    s = joint_s(arm)
    full = np.array([expected_offsets(sine(), s, t, 2.0) for t in times()])
    frames = np.array(FRAMES)
    outside = (frames <= 11) | (frames >= 31)
    inside = (frames >= 16) & (frames <= 26)   # past the ease at both ends
    np.testing.assert_allclose(got[outside], 0.3, atol=1e-6)
    assert np.abs(wrapped(got[inside] - 0.3 - 0.5 * full[inside])).max() < SEGMENT_TOLERANCE
    eased = (frames > 11) & (frames < 16)
    gap = np.abs(wrapped(got[eased] - 0.3))
    assert (gap <= 0.5 * np.abs(full[eased]) + 1e-6).all()  # (fading in)
    # A second wave on another layer adds its own angles.
    other = sine(length=6.0, height=0.3, periods=1, z=8.0)
    add_wave(arm, points=other, layer="Wave 2", cycles=1.0, travel="tail-to-head")
    both = segment_angles(scene, arm, FRAMES)
    second = np.array([expected_offsets(other, s, t, 1.0, sign=1.0) for t in times()])
    assert np.abs(wrapped(both - got - second)).max() < SEGMENT_TOLERANCE


def test_a_muted_wave_does_not_apply_and_the_wave_is_kept_with_the_motion():
    scene, cam, arm, _ = build(base="still")
    before = U.all_keys(arm)
    add_wave(arm, cycles=3.0, frames_per_cycle=None, travel="tail-to-head", amplitude=0.8, interval=(5, 35), ease=4)
    stored = U.addon("store").read_motion(arm, MOTION)
    wave = stored.layers[-1]
    assert (wave.kind, wave.gp_layer, wave.frame) == ("wave", "Wave", FIRST)
    assert (wave.wave.cycles, wave.wave.travel, wave.wave.start, wave.wave.end, wave.wave.ease) == \
        (3.0, "tail-to-head", 5.0, 35.0, 4.0)
    assert abs(wave.wave.amplitude - 0.8) < 1e-6
    ops().edit_layer(bpy.context, arm, MOTION, wave.name, mute=True)
    after = U.all_keys(arm)
    assert after.keys() == before.keys()
    for channel in before:
        np.testing.assert_array_equal(after[channel], before[channel], err_msg=str(channel))


def test_frames_per_cycle():
    scene, cam, arm, _ = build(base="still")
    add_wave(arm, frames_per_cycle=10.0)
    angles = segment_angles(scene, arm, FRAMES)
    np.testing.assert_allclose(angles[:-10], angles[10:], atol=1e-5)
    s = joint_s(arm)
    want = np.array([0.3 + expected_offsets(sine(), s, t, 4.0) for t in times()])  # 40 frames / 10
    assert np.abs(wrapped(angles - want)).max() < SEGMENT_TOLERANCE


@pytest.mark.parametrize("points, settings, words", [
    (sine(length=2.0, height=0.3, periods=1), {}, ["shorter than the body", "draw the wave at least as long as the body"]),
    (sine(), {"travel": "sideways"}, ["a wave travels head-to-tail or tail-to-head, not 'sideways'"]),
    (sine(), {"cycles": 0.0}, ["cycles other than 0"]),
    (sine(), {"interval": (10, 14), "ease": 3}, ["eased over 3 frames", "at least 6 frames"]),
])
def test_bad_waves_are_refused_in_one_line_and_nothing_changes(points, settings, words):
    scene, cam, arm, _ = build(base="still")
    store = U.addon("store")
    keys, layers = U.all_keys(arm), store.read_motion(arm, MOTION).layers
    draw("Sketch", "Wave", FIRST, points)
    with pytest.raises(U.addon("errors").BakeError) as info:
        ops().add_wave(bpy.context, arm, MOTION, "Sketch", "Wave", FIRST, **settings)
    text = str(info.value)
    assert "\n" not in text
    for word in words:
        assert word in text, text
    assert store.read_motion(arm, MOTION).layers == layers
    after = U.all_keys(arm)
    assert after.keys() == keys.keys() and all(np.array_equal(after[c], keys[c]) for c in keys)


def test_add_wave_on_the_command_line_stores_the_layer_and_bakes_what_the_panel_would():
    import os
    scene, cam, arm, _ = build(base="still")
    draw("Sketch", "Wave", FIRST, sine())
    shot = os.path.join(U.tmp_dir(), f"wave-{os.getpid()}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=shot)
    out = shot.replace(".blend", "-out.blend")
    r = U.run_command(shot, "add-wave", "--armature", "Rig", "--motion", MOTION, "--stroke", "Sketch", "--layer",
                      "Wave", "--cycles", "2", "--amplitude", "0.7", "--output", out)
    assert r.returncode == 0, (r.stdout, r.stderr)
    lines = [x for x in r.stdout.splitlines() if x.startswith("spacetime_sketch:")]
    assert len(lines) == 1 and "baked" in lines[0], r.stdout
    listed = U.run_command(out, "list", "--json")
    import json
    layers = json.loads(listed.stdout[listed.stdout.index("{"):listed.stdout.rindex("}") + 1])["motions"][0]["layers"]
    assert layers[-1]["kind"] == "wave" and layers[-1]["wave"]["cycles"] == 2.0 and layers[-1]["frame"] == FIRST
    bpy.ops.wm.open_mainfile(filepath=out)
    scene, arm = bpy.context.scene, bpy.data.objects["Rig"]
    got = segment_angles(scene, arm, FRAMES)
    s = joint_s(arm)
    want = np.array([0.3 + 0.7 * expected_offsets(sine(), s, t, 2.0) for t in times()])
    assert np.abs(wrapped(got - want)).max() < SEGMENT_TOLERANCE
    # Bad input: one line, exit 1, nothing written.
    bad = U.run_command(shot, "add-wave", "--armature", "Rig", "--motion", MOTION, "--stroke", "Sketch", "--layer",
                        "Wave", "--ease", "-2", "--output", shot + ".bad.blend")
    assert bad.returncode == 1, (bad.stdout, bad.stderr)
    assert "ease must be 0 frames or more" in bad.stdout + bad.stderr
    assert not os.path.exists(shot + ".bad.blend")


def test_in_the_panel_add_wave_layer_then_draw_then_bake():
    """The panel's way: Add Wave Layer makes the layer (its Grease Pencil layer made and active), a
    bake before anything is drawn says so and bakes the base alone, the wave drawn there is then
    baked with the layer's settings as the panel sets them."""
    scene, cam, arm, _ = build(base="still")
    bpy.context.view_layer.objects.active = arm
    assert bpy.ops.spacetime_sketch.add_wave_layer() == {'FINISHED'}
    gp = bpy.data.objects["Stroke"]
    assert gp.data.layers.active.name == "Wave"
    item = arm.spacetime_sketch.motions[MOTION]
    layer = item.layers[item.active_layer]
    assert (layer.kind, layer.gp_layer) == ("wave", "Wave")
    assert bpy.ops.spacetime_sketch.bake() == {'FINISHED'}
    np.testing.assert_allclose(segment_angles(scene, arm, FRAMES), 0.3, atol=1e-6)  # (nothing drawn yet)
    draw("Stroke", "Wave", 10, sine())
    layer = arm.spacetime_sketch.motions[MOTION].layers[-1]
    layer.cycles, layer.amplitude = 2.0, 0.6
    assert bpy.ops.spacetime_sketch.bake() == {'FINISHED'}
    got = segment_angles(scene, arm, FRAMES)
    s = joint_s(arm)
    want = np.array([0.3 + 0.6 * expected_offsets(sine(), s, t, 2.0) for t in times()])
    assert np.abs(wrapped(got - want)).max() < SEGMENT_TOLERANCE
    assert arm.spacetime_sketch.motions[MOTION].layers[-1].frame == 10  # (the keyframe it found the wave on)
