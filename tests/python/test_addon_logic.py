"""The add-on's logic that needs no Blender: chains, frame ranges, command-line words."""

import pytest

from spacetime_sketch.chain import parse_chain, parse_frames, resolve_body_line
from spacetime_sketch.cli_args import ArgumentError, build_parser, parse
from spacetime_sketch.errors import BakeError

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
        with pytest.raises(BakeError, match="FIRST_BONE:LAST_BONE"):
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
    (["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "ab"], "FIRST_BONE:LAST_BONE"),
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
