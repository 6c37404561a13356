# SPDX-License-Identifier: GPL-3.0-or-later
"""The command line's words (no bpy): `blender -b shot.blend --command spacetime_sketch bake ...`."""

import argparse

from .chain import parse_chain, parse_frames

PROG = "blender -b shot.blend --command spacetime_sketch"


class ArgumentError(Exception):
    """Bad command-line words; the message is one line."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ArgumentError(message)


def build_parser():
    parser = _Parser(
        prog=PROG,
        description="Bake armature animation from Grease Pencil strokes (Space-Time Sketch).",
    )
    sub = parser.add_subparsers(dest="action", metavar="ACTION")
    sub.required = True
    bake = sub.add_parser(
        "bake",
        help="bake a path-following motion from one stroke onto a chain of bones",
        description=(
            "Bake a path-following motion: the body line of bones from FIRST_BONE to LAST_BONE travels along "
            "the last stroke of the Grease Pencil object's active layer (the drawing shown at the scene's "
            "current frame), as the camera sees it, from the stroke's start at the first frame to its end "
            "at the last. Writes one key per frame on each chain bone's rotation_quaternion and scale "
            "(and location where the bone can move), replacing the chain's keys in the range and keeping "
            "every other key. On bad input it prints one line and writes nothing."
        ),
    )
    bake.add_argument("--stroke", required=True, metavar="GP_OBJECT",
                      help="the Grease Pencil object holding the stroke")
    bake.add_argument("--armature", required=True, metavar="ARMATURE", help="the armature object to animate")
    bake.add_argument("--chain", required=True, metavar="FIRST_BONE:LAST_BONE", type=_chain,
                      help="the body line, from FIRST_BONE's end to LAST_BONE's end: down a chain (a root bone "
                           "to a tip bone), up one, or between two bones of a tree through their common ancestor "
                           "(a tail tip to the head); one bone alone is one segment")
    bake.add_argument("--bone-stretch", choices=("stretch", "volume", "rigid"), default="stretch",
                      help="how bones follow the line's length: 'stretch' along the bone (default, the paper), "
                           "'volume' also scaling the other two axes by 1/sqrt(stretch), 'rigid' keeping bone "
                           "lengths and solving depth instead (loose where the line is out of reach)")
    bake.add_argument("--inherit-stretch", action="store_true",
                      help="let child bones inherit their parent's stretch as the rig's Inherit Scale settings "
                           "say (default: the body line's child bones are set to Inherit Scale None, reported)")
    bake.add_argument("--camera", metavar="CAMERA",
                      help="the camera the stroke is seen through (default: the scene's camera)")
    bake.add_argument("--frames", metavar="START:END", type=_frames,
                      help="the frames to bake, both included (default: the scene's frame range)")
    bake.add_argument("--behavior", choices=("auto", "path", "bounce", "roll"), default="auto",
                      help="curves: 'auto' (default) reads the stroke's geometry part by part: sharp turns back "
                           "(cusps) are contacts of a bounce, loops are rolls, the rest is path following; or "
                           "force one behaviour for the whole stroke")
    bake.add_argument("--joints", choices=("length", "even"), default="length",
                      help="where the joints sit along the line: by the bones' rest lengths (default), or evenly")
    bake.add_argument("--keys", choices=("every-frame", "sparse"), default="every-frame",
                      help="'every-frame' (default): a key on every frame, exact; 'sparse': Bezier keys an animator "
                           "can edit in the Graph Editor: one at least every 16 frames, more where needed to keep "
                           "every joint within --tolerance on screen")
    bake.add_argument("--tolerance", metavar="FRACTION", type=_positive, default=0.002,
                      help="sparse keys: how far a joint may drift on screen from the exact solution, as a fraction "
                           "of the body line's length in the view (default 0.002)")
    bake.add_argument("--report", metavar="FILE.json",
                      help="also write what was baked and what was detected where (parts with their frames, "
                           "contacts, cusps, loops) to this JSON file")
    bake.add_argument("--timing", choices=("pen", "index", "arc"), default="pen",
                      help="curves: the stroke's clock: the pen's recorded timing when usable (default; falls back "
                           "to the sample index when the stroke has none), the sample index (the paper's default), "
                           "or arc length (uniform stretch: the body keeps its length)")
    bake.add_argument("--lines", choices=("auto", "curve", "keys"), default="auto",
                      help="what the strokes are: 'curve', one space-time curve (the last stroke; path following); "
                           "'keys', one line of action per Grease Pencil keyframe of the active layer, interpolated "
                           "between those frames; 'auto' (default): keys when the layer has strokes on two or more "
                           "keyframes, else curve")
    bake.add_argument("--stretch", metavar="FACTOR", type=_non_negative, default=1.0,
                      help="squash and stretch from drawing speed (curves): 1 as drawn (default), 0 rigid "
                           "(no squash or stretch), above 1 exaggerated")
    bake.add_argument("--max-stretch", metavar="RATIO", type=_at_least_one, default=None,
                      help="clamp each bone's stretch to [1/RATIO, RATIO] (default: no clamp)")
    bake.add_argument("--allow-bone", action="append", default=[], metavar="NAME", dest="allow_bones",
                      help="key this bone of the line even though the rig moves it itself (a constraint, an IK "
                           "chain, a driver, a Rigify MCH-/ORG-/DEF- name or a hidden bone collection); "
                           "repeat for several (default: such bones are refused)")
    bake.add_argument("--output", metavar="OUT.blend",
                      help="save the result to this file (default: save the opened file in place)")
    return parser


def _chain(text):
    try:
        return parse_chain(text)
    except Exception as exc:  # argparse reports type errors by message
        raise argparse.ArgumentTypeError(str(exc)) from None


def _number(low, strict=False, what="a number", finite=True):
    """An argparse type: a float >= low (> low when strict), finite unless finite=False."""
    def convert(text):
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        ok = (value > low if strict else value >= low) and (not finite or value < float("inf"))
        if not ok:
            raise argparse.ArgumentTypeError(f"takes {what} {'>' if strict else '>='} {low:g}, got {text!r}")
        return value
    return convert


_non_negative = _number(0.0)
_positive = _number(0.0, strict=True)
_at_least_one = _number(1.0, what="a ratio", finite=False)


def _frames(text):
    try:
        return parse_frames(text)
    except Exception as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parse(argv):
    """Parsed arguments; raises ArgumentError (one line) on bad words. --help raises SystemExit(0)."""
    return build_parser().parse_args(argv)
