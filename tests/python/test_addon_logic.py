"""The add-on's logic that needs no Blender: chains, frame ranges, command-line words."""

import numpy as np
import pytest

from spacetime_sketch.chain import check_frames, parse_chain, parse_frames, resolve_body_line
from spacetime_sketch.cli_args import ArgumentError, build_parser, parse
from spacetime_sketch.errors import BakeError
from spacetime_sketch.nla import StripTime, identity

# A tree: root -> spine -> neck -> head, spine -> arm.L; tail.001 -> tail.002 (separate).
PARENTS = {"root": None, "spine": "root", "neck": "spine", "head": "neck", "arm.L": "spine",
           "tail.001": None, "tail.002": "tail.001"}


def test_body_line_down_a_chain():
    assert resolve_body_line(PARENTS, "spine", "head") == (["spine", "neck", "head"], 0)
    assert resolve_body_line(PARENTS, "root", "arm.L") == (["root", "spine", "arm.L"], 0)


def test_body_line_up_a_chain_ends_at_the_ancestor():
    assert resolve_body_line(PARENTS, "head", "spine") == (["head", "neck", "spine"], 2)


def test_body_line_through_the_common_ancestor():
    # arm.L -> spine (the common ancestor) -> neck -> head: the solve goes outward from spine.
    assert resolve_body_line(PARENTS, "arm.L", "head") == (["arm.L", "spine", "neck", "head"], 1)
    assert resolve_body_line(PARENTS, "head", "arm.L") == (["head", "neck", "spine", "arm.L"], 2)


def test_single_bone_line():
    assert resolve_body_line(PARENTS, "neck", "neck") == (["neck"], 0)


@pytest.mark.parametrize("first, last, message", [
    ("spine", "nope", "no bone named 'nope'"),
    ("nope", "head", "no bone named 'nope'"),
    ("tail.002", "head", "'tail.002' and 'head' of armature 'Rig' have no common ancestor .*'tail.001' and 'root'"),
])
def test_body_line_errors(first, last, message):
    with pytest.raises(BakeError, match=message):
        resolve_body_line(PARENTS, first, last, "armature 'Rig'")


def test_parse_chain_and_frames():
    assert parse_chain("spine:head") == ("spine", "head")
    assert parse_chain("DEF-spine.001:DEF-spine.006") == ("DEF-spine.001", "DEF-spine.006")
    assert parse_frames("1:250") == (1, 250)
    assert parse_frames("-10:10") == (-10, 10)
    for bad in ("spine", ":head", "spine:", "a:b:c"):
        with pytest.raises(BakeError, match="FROM_BONE:TO_BONE"):
            parse_chain(bad)
    for bad in ("1", "a:b", "1.5:3", "10:5", "5:5"):
        with pytest.raises(BakeError):
            parse_frames(bad)


def test_command_line_words():
    args = parse(["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "a:b", "--frames", "3:9"])
    assert (args.stroke, args.armature, args.chain, args.frames) == ("GP", "Rig", ("a", "b"), (3, 9))
    assert args.camera is None and args.output is None and args.timing == "pen"
    assert args.lines == "auto" and args.stretch == 1.0 and args.max_stretch is None and args.joints == "length"
    args = parse(["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "a:b", "--lines", "keys",
                  "--stretch", "0", "--max-stretch", "1.5"])
    assert (args.lines, args.stretch, args.max_stretch) == ("keys", 0.0, 1.5)


@pytest.mark.parametrize("argv, message", [
    ([], "required"),
    (["bake", "--armature", "Rig", "--chain", "a:b"], "--stroke"),
    (["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "ab"], "FROM_BONE:TO_BONE"),
    (["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "a:b", "--frames", "9:3"], "reversed"),
    (["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "a:b", "--bogus"], "unrecognized"),
    (["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "a:b", "--stretch", "-1"], "number >= 0"),
    (["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "a:b", "--stretch", "nan"], "number >= 0"),
    (["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "a:b", "--max-stretch", "0.5"], "ratio >= 1"),
    (["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "a:b", "--lines", "both"], "invalid choice"),
])
def test_bad_command_line_words_are_one_line(argv, message):
    with pytest.raises(ArgumentError, match=message) as info:
        parse(argv)
    assert "\n" not in str(info.value)


def test_help_names_every_option(capsys):
    with pytest.raises(SystemExit) as info:
        parse(["bake", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    for option in ("--stroke", "--armature", "--chain", "--camera", "--frames", "--timing", "--output",
                   "--lines", "--stretch", "--max-stretch", "--joints"):
        assert option in text
    assert build_parser().prog.endswith("--command spacetime_sketch")


def test_frames_inside_the_scene():
    check_frames(1, 48, scene_range=(1, 48))
    check_frames(10, 20, scene_range=(1, 48))
    for first, last in ((0, 30), (40, 49), (-5, 100)):
        with pytest.raises(BakeError, match=f"frame range {first}-{last} goes outside the scene's frames 1-48") as info:
            check_frames(first, last, scene_range=(1, 48))
        assert "\n" not in str(info.value)
    with pytest.raises(BakeError, match="empty or reversed"):
        check_frames(30, 10, scene_range=(1, 48))


# The action frames an NLA strip shows at scene frames, computed by hand from Blender's rule:
# action_start + ((f - start) mod (length * scale)) / scale, or from the action's end when reversed,
# and the last repeat's end at the strip's end when the repeats are whole.
@pytest.mark.parametrize("timing, frames, expected", [
    (StripTime("S", 20, 78, 1, 30, scale=2.0), [20, 21, 50, 78], [1, 1.5, 16, 30]),
    (StripTime("S", 20, 78, 1, 30, scale=2.0), [25, 26, 70], [3.5, 4, 26]),
    (StripTime("S", 10, 40, 1, 11, repeat=3.0), [20, 25, 29], [1, 6, 10]),       # the second repeat
    (StripTime("S", 10, 40, 1, 11, repeat=3.0), [31, 35, 40], [2, 6, 11]),       # the last, to its end
    (StripTime("S", 0, 15, 0, 10, repeat=1.5), [10, 12, 15], [0, 2, 5]),         # half a repeat: no end rule
    (StripTime("S", 0, 10, 0, 10, reverse=True), [0, 3, 10], [10, 7, 0]),
    (StripTime("S", 5, 20, 2, 12, scale=-1.5, reverse=True), [5, 8, 20], [12, 10, 2]),  # |scale|
])
def test_strip_time_maps_scene_frames_to_action_frames(timing, frames, expected):
    np.testing.assert_allclose(timing.scene_to_action(frames), expected, atol=1e-9)


@pytest.mark.parametrize("timing, frames, message", [
    (StripTime("Walk", 20, 78, 1, 30, scale=2.0), [1, 30], "frames 1-30 are not all inside the strip 'Walk'"),
    (StripTime("Walk", 20, 78, 1, 30, scale=2.0), [70, 79], "not all inside the strip 'Walk' being tweaked "
                                                           r"\(frames 20-78\)"),
    (StripTime("Walk", 10, 40, 1, 11, repeat=3.0), [15, 25], "more than one repeat of the strip 'Walk'"),
    (StripTime("Walk", 10, 40, 1, 11, repeat=3.0), [10, 20], "more than one repeat"),  # 20 starts the second
])
def test_strip_time_refuses_frames_it_cannot_key(timing, frames, message):
    with pytest.raises(BakeError, match=message) as info:
        timing.scene_to_action(np.arange(frames[0], frames[1] + 1.0))
    assert "\n" not in str(info.value)


def test_identity_time():
    np.testing.assert_array_equal(identity([3, 4, 5]), [3.0, 4.0, 5.0])


@pytest.mark.parametrize("option, value, message", [
    ("--stretch", "-1", "takes a number >= 0"),
    ("--stretch", "inf", "takes a number >= 0"),
    ("--tolerance", "0", "takes a number > 0"),
    ("--tolerance", "nan", "takes a number > 0"),
    ("--max-stretch", "0.5", "takes a ratio >= 1"),
    ("--bone-stretch", "soft", "invalid choice"),
    ("--keys", "some", "invalid choice"),
])
def test_bad_numbers_and_choices(option, value, message):
    with pytest.raises(ArgumentError, match=message):
        parse(["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "a:b", option, value])


def test_new_options_parse():
    args = parse(["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "a:b", "--keys", "sparse",
                  "--tolerance", "0.01", "--bone-stretch", "rigid", "--inherit-stretch", "--max-stretch", "inf"])
    assert (args.keys, args.tolerance, args.bone_stretch, args.inherit_stretch) == ("sparse", 0.01, "rigid", True)
    assert args.max_stretch == float("inf")
