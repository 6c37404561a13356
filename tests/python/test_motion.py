"""A motion as plain data (addon/motion.py): what is refused as damaged, how over-sketched keys
follow their keyframes, numbers as the file keeps them, and the command line's words for motions."""

import dataclasses

import pytest

from spacetime_sketch import motion as M
from spacetime_sketch.cli_args import ArgumentError, parse, settings_of
from spacetime_sketch.errors import BakeError


def motion(**kw):
    m = M.new_motion("spine", "b0", "b3", "Sketch", "Path", 1)
    return dataclasses.replace(m, **kw)


def over(keys=(), name="Over-sketch", kind=M.OVERSKETCH, **kw):
    return M.Layer(name=name, kind=kind, stroke="Sketch", gp_layer="Over-sketch", keys=list(keys), **kw)


def test_a_new_motion_is_its_base_and_valid():
    m = motion()
    M.validate(m)
    assert m.base.kind == M.BASE and (m.base.stroke, m.base.gp_layer, m.base.frame) == ("Sketch", "Path", 1)
    assert m.settings == M.Settings() and m.frames is None and m.camera == ""
    assert M.applied_layers(dataclasses.replace(m, layers=m.layers + [over(), over(name="Muted", mute=True)])) \
        == [over()]


def base_muted(m):
    return dataclasses.replace(m, layers=[dataclasses.replace(m.base, mute=True)])


@pytest.mark.parametrize("change, words", [
    (lambda m: dataclasses.replace(m, from_bone=""), "no From or To bone"),
    (lambda m: dataclasses.replace(m, frames=(10, 10), range="custom"), "frame range 10-10 is empty or reversed"),
    (lambda m: dataclasses.replace(m, settings=dataclasses.replace(m.settings, timing="clock")),
     "setting timing is 'clock'"),
    (lambda m: dataclasses.replace(m, settings=dataclasses.replace(m.settings, tolerance=0.0)), "setting tolerance"),
    (lambda m: dataclasses.replace(m, settings=dataclasses.replace(m.settings, max_stretch=0.5)), "max_stretch"),
    (lambda m: dataclasses.replace(m, layers=[]), "no layers"),
    (lambda m: dataclasses.replace(m, layers=[over()]), "its base is not its first layer"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [m.base]), "second base"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [over(), over()]), "two of its layers are named"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [over(kind="mystery")]), "unknown kind 'mystery'"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [over(kind="secondary")]),
     "secondary layer 'Over-sketch' has no body line"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [dataclasses.replace(over(kind="secondary"), secondary=M.SecondarySettings(
        "w0", "w1", wins="both"))]), "has wins 'both'"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [over(kind="wave")]), "wave layer 'Over-sketch' has no wave settings"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [dataclasses.replace(over(kind="wave"), frame=3, wave=M.WaveSettings(
        travel="up"))]), "travels 'up'"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [dataclasses.replace(over(kind="wave"), frame=3, wave=M.WaveSettings(
        start=5.0, end=2.0))]), "has an interval 5.0-2.0"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [dataclasses.replace(over(), wave=M.WaveSettings())]),
     "holds wave settings but is a oversketch"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [M.Layer(name="Twist", kind=M.TWIST, stroke="", gp_layer="",
                                                                 cans=[M.Can(1.5, 3.0, 0.1)])]),
     "twist layer 'Twist' has a can at 1.5@3.0"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [M.Layer(name="Twist", kind=M.TWIST, stroke="", gp_layer="",
                                                                 cans=[M.Can(0.5, 3.0, 0.1), M.Can(0.5, 3.0, 0.2)])]),
     "two cans at 0.5@3"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [dataclasses.replace(over(), cans=[M.Can(0.5, 3.0, 0.1)])]),
     "holds twist cans but is a oversketch"),
    (base_muted, "its base is muted"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [over([M.KeySettings(4), M.KeySettings(4)])]),
     "two keys at frame 4"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [over([M.KeySettings(4, before=-1.0, after=2.0)])]),
     "interval before it of -1.0"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [over([M.KeySettings(
        4, reference=[(0.0, 0, 0), (0.6, 1, 0), (0.5, 2, 0), (1.0, 3, 0)])])]), "reference of 4 points that does"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [over([M.KeySettings(
        4, reference=[(0.0, 0, 0), (0.9, 1, 0)])])]), "rise from 0 to 1"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [over([M.KeySettings(4, reference=[(0, 0)] * 3)])]),
     "reference of 3 points"),
    (lambda m: dataclasses.replace(m, layers=m.layers + [over([M.KeySettings(4, time="later")])]), "time 'later'"),
])
def test_damaged_motions_are_refused_whole(change, words):
    with pytest.raises(BakeError, match="is damaged: .*" + words) as info:
        M.validate(change(motion()))
    assert "\n" not in str(info.value) and "it was not read" in str(info.value)


def test_keys_keep_their_settings_where_their_keyframes_are():
    layer = over([M.KeySettings(10, before=3.0, after=4.0), M.KeySettings(30, relative=True)])
    keys, dropped = M.keys_of_layer(layer, [30, 10, 50])
    assert [k.frame for k in keys] == [10, 30, 50] and dropped == []
    assert (keys[0].before, keys[0].after) == (3.0, 4.0) and keys[1].relative
    assert keys[2] == M.KeySettings(50)  # a new keyframe: the defaults


def test_keys_follow_keyframes_slid_in_the_dope_sheet():
    layer = over([M.KeySettings(10, before=3.0, after=4.0), M.KeySettings(30, relative=True),
                  M.KeySettings(60, time="curve")])
    # Everything slid by 5 frames: each key keeps its settings.
    keys, dropped = M.keys_of_layer(layer, [15, 35, 65])
    assert [(k.frame, k.before, k.relative, k.time) for k in keys] == [
        (15, 3.0, False, "frame"), (35, None, True, "frame"), (65, None, False, "curve")]
    assert dropped == []
    # One slid, and a new keyframe after them all.
    keys, dropped = M.keys_of_layer(layer, [10, 38, 60, 90])
    assert [(k.frame, k.relative) for k in keys] == [(10, False), (38, True), (60, False), (90, False)]
    assert keys[2].time == "curve" and keys[3] == M.KeySettings(90)
    # A keyframe deleted: its settings are dropped (and said).
    keys, dropped = M.keys_of_layer(layer, [10, 60])
    assert [k.frame for k in keys] == [10, 60] and dropped == [30]
    # All gone.
    assert M.keys_of_layer(layer, []) == ([], [10, 30, 60])


def test_numbers_as_the_file_keeps_them():
    m = motion(settings=M.Settings(tolerance=0.002, stretch=1.1, max_stretch=2.2),
               layers=motion().layers + [over([M.KeySettings(5, before=0.1, after=2.0, relative=True,
                                                             reference=[(0.0, 0.1, 0.2), (0.3, 1.1, 1.2),
                                                                        (1.0, 2.1, 2.2)])])])
    stored = M.as_stored(m)
    import struct
    f32 = lambda x: struct.unpack("f", struct.pack("f", x))[0]  # noqa: E731
    assert stored.settings.tolerance == f32(0.002) != 0.002
    assert stored.settings.max_stretch == f32(2.2) and stored.settings.stretch == f32(1.1)
    key = stored.layers[1].keys[0]
    assert key.before == f32(0.1) and key.reference[1] == (f32(0.3), f32(1.1), f32(1.2))
    assert M.as_stored(stored) == stored  # rounding twice changes nothing
    M.validate(stored)


def test_each_layer_reads_grease_pencil_strokes_of_its_own():
    m = motion(layers=motion().layers + [over(), dataclasses.replace(over(), name="Top", gp_layer="Top")])
    M.check_layers_apart(m)
    on_base = dataclasses.replace(m, layers=m.layers + [dataclasses.replace(over(), name="Mine", gp_layer="Path")])
    with pytest.raises(BakeError, match="layer 'Mine' of motion 'spine' reads the Grease Pencil layer 'Path' of "
                                        "'Sketch', as the motion's base does"):
        M.check_layers_apart(on_base)
    twice = dataclasses.replace(m, layers=m.layers + [dataclasses.replace(over(), name="Again")])
    with pytest.raises(BakeError, match="as its layer 'Over-sketch' does"):
        M.check_layers_apart(twice)


def test_intervals_must_hold_their_key():
    assert M.interval_offsets(20, (12, 30)) == (8.0, 10.0)
    for interval in ((20, 30), (10, 20), (25, 30)):
        with pytest.raises(BakeError, match="does not hold its key at frame 20"):
            M.interval_offsets(20, interval)


def test_names():
    assert M.default_name("spine", "head") == "spine-head" and M.default_name("jaw", "jaw") == "jaw"
    assert M.unique_name("spine", {"a"}) == "spine"
    assert M.unique_name("spine", {"spine", "spine.001"}) == "spine.002"


def test_a_copy_is_its_own():
    m = motion(layers=motion().layers + [over([M.KeySettings(5, relative=True,
                                                             reference=[(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)])])],
               settings=M.Settings(allow_bones=("MCH-x",)))
    c = M.copied(m, "wolf", "spine", "spine.003", {"Sketch": "Sketch (wolf)"})
    assert (c.name, c.from_bone, c.to_bone) == ("wolf", "spine", "spine.003")
    assert [layer.stroke for layer in c.layers] == ["Sketch (wolf)", "Sketch (wolf)"]
    assert c.settings.allow_bones == ()  # bones allowed on one rig are not allowed on another
    c.layers[1].keys[0].reference[0] = (0.0, 9.0, 9.0)
    assert m.layers[1].keys[0].reference[0] == (0.0, 0.0, 0.0)
    assert m.name == "spine" and m.layers[0].stroke == "Sketch"


def test_the_commands_words():
    a = parse(["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "a:b", "--motion", "walk", "--replace",
               "--key-span", "6", "--allow-bone", "MCH-x", "--allow-bone", "ORG-y"])
    assert (a.motion, a.replace, a.key_span, a.allow_bones) == ("walk", True, 6.0, ["MCH-x", "ORG-y"])
    s = settings_of(a)
    assert s["allow_bones"] == ("MCH-x", "ORG-y") and s["keys"] == "every-frame" and s["max_stretch"] is None
    a = parse(["add-key", "--armature", "Rig", "--motion", "walk", "--stroke", "GP", "--frame", "12",
               "--interval", "4:20", "--time", "curve", "--relative"])
    assert (a.frame, a.interval, a.time, a.relative, a.layer) == (12, (4.0, 20.0), "curve", True, None)
    a = parse(["rebake", "--all"])
    assert a.all and a.armature is None and a.motion is None
    a = parse(["layer", "--armature", "Rig", "--motion", "walk", "--layer", "Over-sketch", "--mute", "--move", "up"])
    assert (a.mute, a.move, a.remove, a.no_bake) == (True, "up", False, False)
    a = parse(["set", "--armature", "Rig", "--motion", "walk", "--timing", "arc"])
    s = settings_of(a)
    assert s["timing"] == "arc" and all(v is None for k, v in s.items() if k != "timing")  # the rest stays
    a = parse(["set", "--armature", "Rig", "--motion", "walk", "--no-inherit-stretch"])
    assert settings_of(a)["inherit_stretch"] is False
    a = parse(["copy-motion", "--armature", "Shark", "--motion", "swim", "--to-armature", "Wolf", "--chain",
               "spine:spine.003"])
    assert (a.to_armature, a.chain, a.share_strokes) == ("Wolf", ("spine", "spine.003"), False)
    assert parse(["list", "--json"]).json


@pytest.mark.parametrize("argv, words", [
    (["add-key", "--armature", "Rig", "--motion", "m", "--stroke", "GP", "--frame", "5", "--interval", "9:3"],
     "A before B"),
    (["add-key", "--armature", "Rig", "--motion", "m", "--stroke", "GP", "--frame", "x"], "invalid int"),
    (["rebake", "--armature", "Rig"], "one of the arguments --motion --all is required"),
    (["rebake", "--motion", "m", "--all"], "not allowed with"),
    (["layer", "--armature", "Rig", "--motion", "m", "--layer", "L", "--mute", "--unmute"], "not allowed with"),
    (["set", "--armature", "Rig", "--motion", "m", "--frames", "1:5", "--range", "scene"], "not allowed with"),
])
def test_bad_motion_words_are_one_line(argv, words):
    with pytest.raises(ArgumentError, match=words) as info:
        parse(argv)
    assert "\n" not in str(info.value)


def test_a_waves_interval_and_cycles_in_the_cores_time():
    w = M.WaveSettings(start=11.0, end=31.0, ease=5.0)
    assert M.wave_influence(w, (1, 41)) == pytest.approx((0.25, 0.375, 0.25, 0.75))
    assert M.wave_influence(M.WaveSettings(), (1, 41)) is None
    assert M.wave_cycles(M.WaveSettings(cycles=3.0), (1, 41)) == 3.0
    assert M.wave_cycles(M.WaveSettings(frames_per_cycle=10.0), (1, 41)) == 4.0


def test_wave_options_on_the_command_line():
    a = parse(["add-wave", "--armature", "Rig", "--motion", "m", "--stroke", "GP", "--layer", "Wave",
               "--frames-per-cycle", "12", "--travel", "tail-to-head", "--amplitude", "0.5", "--interval", "5:30",
               "--ease", "4"])
    assert (a.action, a.frames_per_cycle, a.cycles, a.travel, a.amplitude, a.interval, a.ease, a.frame) == \
        ("add-wave", 12.0, None, "tail-to-head", 0.5, (5.0, 30.0), 4.0, None)
    with pytest.raises(ArgumentError):
        parse(["add-wave", "--armature", "Rig", "--motion", "m", "--stroke", "GP", "--cycles", "2",
               "--frames-per-cycle", "12"])


def test_twist_cans_on_the_command_line_and_in_order():
    a = parse(["add-twist", "--armature", "Rig", "--motion", "m", "--at", "0.5@24:90", "--at", "1@1:-30"])
    assert (a.action, a.at, a.layer) == ("add-twist", [(0.5, 24.0, 90.0), (1.0, 1.0, -30.0)], "Twist")
    for bad in ("0.5", "0.5@24", "x@1:2"):
        with pytest.raises(ArgumentError):
            parse(["add-twist", "--armature", "Rig", "--motion", "m", "--at", bad])
    cans = M.with_cans([M.Can(0.5, 24.0, 1.0)], [M.Can(0.0, 1.0, 0.0), M.Can(0.5, 24.0, 2.0)])
    assert cans == [M.Can(0.0, 1.0, 0.0), M.Can(0.5, 24.0, 2.0)]
    m = motion()
    M.validate(dataclasses.replace(m, layers=m.layers + [M.Layer(name="Twist", kind=M.TWIST, stroke="", gp_layer="",
                                                                 cans=cans)]))


def test_a_secondary_line_bakes_as_its_own_key_lines_motion_over_the_main_ones_frames():
    m = motion()
    layer = M.Layer(name="w0-w1", kind=M.SECONDARY, stroke="Wing", gp_layer="Keys",
                    secondary=M.SecondarySettings("w0", "w1", camera="Top", loop=12.0))
    sub = M.secondary_motion(m, layer, (5, 60))
    assert (sub.from_bone, sub.to_bone, sub.camera, sub.frames, sub.range) == ("w0", "w1", "Top", (5, 60), "custom")
    assert (sub.settings.lines, sub.settings.loop) == ("keys", 12.0)
    assert (sub.base.stroke, sub.base.gp_layer) == ("Wing", "Keys")
    M.validate(sub)
    a = parse(["add-secondary", "--armature", "Rig", "--motion", "m", "--chain", "w0:w1", "--stroke", "Wing",
               "--camera", "Top", "--loop", "12", "--wins", "secondary"])
    assert (a.chain, a.camera, a.loop, a.wins, a.mirror) == (("w0", "w1"), "Top", 12.0, "secondary", False)
    assert parse(["add-secondary", "--armature", "Rig", "--motion", "m", "--chain", "w0.L:w1.L", "--stroke", "Wing",
                  "--mirror"]).mirror
