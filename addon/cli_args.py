# SPDX-License-Identifier: GPL-3.0-or-later
"""The command line's words (no bpy): `blender -b shot.blend --command spacetime_sketch ACTION ...`.

The commands are the panel's operations (operations.py), by the same names: a motion's body line
runs From a bone To a bone (--chain FROM_BONE:TO_BONE), its settings are the panel's.
"""

import argparse

from .chain import parse_chain, parse_frames

PROG = "blender -b shot.blend --command spacetime_sketch"


class ArgumentError(Exception):
    """Bad command-line words; the message is one line."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ArgumentError(message)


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


def _interval(text):
    """'A:B' -> (a, b) frames (numbers, a < b)."""
    a, sep, b = text.partition(":")
    try:
        if not sep:
            raise ValueError
        start, end = float(a), float(b)
    except ValueError:
        raise argparse.ArgumentTypeError(f"takes A:B (frames), got {text!r}") from None
    if not end > start:
        raise argparse.ArgumentTypeError(f"takes A:B with A before B, got {text!r}")
    return start, end


def _can(text):
    """'S@FRAME:DEGREES' -> (s, frame, degrees); 'S@curve=U:DEGREES' -> (s, None, degrees, u): at the
    point u of the space-time curve (a fraction of its length)."""
    place, at, rest = text.partition("@")
    frame, colon, degrees = rest.partition(":")
    try:
        if not (at and colon):
            raise ValueError
        if frame.startswith("curve="):
            return float(place), None, float(degrees), float(frame[len("curve="):])
        return float(place), float(frame), float(degrees)
    except ValueError:
        raise argparse.ArgumentTypeError(f"takes S@FRAME:DEGREES or S@curve=U:DEGREES (e.g. 0.5@24:90, "
                                         f"0.5@curve=0.3:90), got {text!r}") from None


def _setting_options(parser, defaults):
    """The bake settings, as options. defaults: the values when an option is not given (a new
    motion's defaults), or None for all (a stored motion's setting stays as it is)."""
    def default(value):
        return None if defaults is None else value
    parser.add_argument("--lines", choices=("auto", "curve", "keys"), default=default("auto"),
                        help="what the base strokes are: 'curve', one space-time curve (the last stroke; path "
                             "following); 'keys', one line of action per Grease Pencil keyframe of the layer, "
                             "interpolated between those frames; 'auto' (default): keys when the layer has strokes on "
                             "two or more keyframes, else curve")
    parser.add_argument("--behavior", choices=("auto", "path", "bounce", "roll"), default=default("auto"),
                        help="curves: 'auto' (default) reads the stroke's geometry part by part: sharp turns back "
                             "(cusps) are contacts of a bounce, loops are rolls, the rest is path following; or force "
                             "one behaviour for the whole stroke")
    parser.add_argument("--timing", choices=("pen", "index", "arc"), default=default("pen"),
                        help="curves: the stroke's clock: the pen's recorded timing when usable (default; falls back "
                             "to the sample index when the stroke has none), the sample index (the paper's default), "
                             "or arc length (uniform stretch: the body keeps its length)")
    parser.add_argument("--stretch", metavar="FACTOR", type=_non_negative, default=default(1.0),
                        help="squash and stretch from drawing speed (curves): 1 as drawn (default), 0 rigid (no "
                             "squash or stretch), above 1 exaggerated")
    parser.add_argument("--max-stretch", metavar="RATIO", type=_at_least_one, default=None,
                        help="clamp each bone's stretch to [1/RATIO, RATIO] (default: no clamp; inf: none)")
    parser.add_argument("--joints", choices=("length", "even"), default=default("length"),
                        help="where the joints sit along the line: by the bones' rest lengths (default), or evenly")
    parser.add_argument("--bone-stretch", choices=("stretch", "volume", "rigid"), default=default("stretch"),
                        help="how bones follow the line's length: 'stretch' along the bone (default, the paper), "
                             "'volume' also scaling the other two axes by 1/sqrt(stretch), 'rigid' keeping bone "
                             "lengths and solving depth instead (loose where the line is out of reach)")
    inherit = parser.add_mutually_exclusive_group()
    inherit.add_argument("--inherit-stretch", action="store_true", default=default(False),
                         help="let child bones inherit their parent's stretch as the rig's Inherit Scale settings say "
                              "(default: the body line's child bones are set to Inherit Scale None, reported)")
    if defaults is None:
        inherit.add_argument("--no-inherit-stretch", action="store_false", dest="inherit_stretch", default=None,
                             help="set the body line's child bones to Inherit Scale None again")
    parser.add_argument("--keys", choices=("every-frame", "sparse"), default=default("every-frame"),
                        help="'every-frame' (default): a key on every frame, exact; 'sparse': Bezier keys an animator "
                             "can edit in the Graph Editor: one at least every 16 frames, more where needed to keep "
                             "every joint within --tolerance on screen")
    parser.add_argument("--tolerance", metavar="FRACTION", type=_positive, default=default(0.002),
                        help="sparse keys: how far a joint may drift on screen from the exact solution, as a fraction "
                             "of the body line's length in the view (default 0.002)")
    parser.add_argument("--speed", metavar="FACTOR", type=_positive, default=default(1.0),
                        help="a motion as long as its drawing: how many times as fast as drawn (default 1: real time "
                             "at the scene's frame rate)")
    parser.add_argument("--loop", metavar="FRAMES", type=_number(0.0), default=default(0.0),
                        help="key lines: repeat them every FRAMES frames, smoothly across the seam (a flap; default "
                             "0: no loop)")
    parser.add_argument("--key-span", metavar="FRAMES", type=_positive, default=default(10.0),
                        help="over-sketched keys: the frames each side a key blends over when it has no neighbouring "
                             "key there (default 10)")
    parser.add_argument("--allow-bone", action="append", default=None if defaults is None else [], metavar="NAME",
                        dest="allow_bones",
                        help="key this bone although the rig protects it (a mechanism, deform or constrained bone); "
                             "repeat for more bones")


def _output(parser):
    parser.add_argument("--output", metavar="OUT.blend",
                        help="save the result to this file and leave the opened one untouched (default: save in place)")


def _motion_options(parser, motion_required=True):
    parser.add_argument("--armature", required=True, metavar="ARMATURE", help="the armature object holding the motion")
    parser.add_argument("--motion", required=motion_required, metavar="NAME", help="the motion's name (see list)")


def build_parser():
    parser = _Parser(prog=PROG, description="Space-Time Sketch: motions of armatures from Grease Pencil strokes. Each "
                                            "command saves the file (or --output) and prints one line; on bad input it "
                                            "prints one line naming the problem, exits 1 and writes nothing.")
    sub = parser.add_subparsers(dest="action", metavar="ACTION")
    sub.required = True

    bake = sub.add_parser(
        "bake", help="make a motion from a stroke and bake it",
        description="Make a motion and bake it: the body line of bones from FROM_BONE to TO_BONE travels along the "
                    "last stroke of the Grease Pencil object's active layer (the drawing shown at the scene's current "
                    "frame), as the camera sees it, from the stroke's start at the first frame to its end at the last "
                    "(or, with key lines, lies on each keyframe's line at its frame). The motion is stored on the "
                    "armature with its settings, for rebake and over-sketching. Writes keys on each line bone's "
                    "rotation_quaternion and scale (and location where the bone can move), replacing the line's keys "
                    "in the range and keeping every other key.")
    bake.add_argument("--stroke", required=True, metavar="GP_OBJECT", help="the Grease Pencil object holding the stroke")
    bake.add_argument("--armature", required=True, metavar="ARMATURE", help="the armature object to animate")
    bake.add_argument("--chain", required=True, metavar="FROM_BONE:TO_BONE", type=_chain,
                      help="the body line, from FROM_BONE's end to TO_BONE's end: down a chain (a root bone to a tip "
                           "bone), up one, or between two bones of a tree through their common ancestor (a tail tip "
                           "to the head); one bone alone is one segment")
    bake.add_argument("--camera", metavar="CAMERA", help="the camera the stroke is seen through (default: the scene's)")
    frames = bake.add_mutually_exclusive_group()
    frames.add_argument("--frames", metavar="START:END", type=_frames,
                        help="the frames to bake, both included (default: as long as the drawing took, at --speed, "
                             "from --start, when the stroke has pen timing; else the scene's frame range)")
    frames.add_argument("--scene-range", action="store_true", help="bake over the scene's frame range")
    bake.add_argument("--start", metavar="FRAME", type=int,
                      help="a motion as long as its drawing starts here (default: the scene's first frame)")
    bake.add_argument("--motion", metavar="NAME", help="the motion's name (default: after the body line, FROM-TO)")
    bake.add_argument("--replace", action="store_true", help="replace a motion of that name (default: refuse)")
    _setting_options(bake, defaults=True)
    bake.add_argument("--report", metavar="FILE.json",
                      help="also write what was baked and what was detected where (parts with their frames, "
                           "contacts, cusps, loops, over-sketched keys) to this JSON file")
    _output(bake)

    rebake = sub.add_parser(
        "rebake", help="bake stored motions again from their strokes",
        description="Bake stored motions again, from their strokes as they are now (what a farm runs after an "
                    "animator sketched in the GUI). Every motion is checked before any is written.")
    rebake.add_argument("--armature", metavar="ARMATURE", help="the armature whose motions to bake (with --all: "
                                                               "default every armature)")
    which = rebake.add_mutually_exclusive_group(required=True)
    which.add_argument("--motion", metavar="NAME", help="one motion of the armature")
    which.add_argument("--all", action="store_true", help="every motion (of the armature, or of the file)")
    rebake.add_argument("--report", metavar="FILE.json", help="also write what was baked to this JSON file")
    _output(rebake)

    add_key = sub.add_parser(
        "add-key", help="over-sketch: make a stroke drawn on a frame a key of a motion, and re-bake",
        description="Over-sketching (paper Sec. 5.1): the stroke drawn at FRAME on a Grease Pencil layer becomes a key "
                    "of the motion: at its time the body lies on it, and over its interval of influence the motion "
                    "blends to it and back. The motion's over-sketch layer for that Grease Pencil layer is made when "
                    "missing. Then the motion is baked again.")
    _motion_options(add_key)
    add_key.add_argument("--stroke", required=True, metavar="GP_OBJECT", help="the Grease Pencil object holding the key")
    add_key.add_argument("--layer", metavar="GP_LAYER", help="its layer holding the key (default: the active one)")
    add_key.add_argument("--frame", required=True, type=int, metavar="FRAME", help="the frame the key is drawn on")
    add_key.add_argument("--interval", metavar="A:B", type=_interval,
                         help="the interval of influence, frames A to B around FRAME (default: from the neighbouring "
                              "keys, or the motion's key span each side)")
    add_key.add_argument("--time", choices=("frame", "curve"), default="frame",
                         help="the key's time: its frame (default), or, on a space-time curve, when the body passes the "
                              "curve's point nearest to the key")
    add_key.add_argument("--relative", action="store_true",
                         help="keep the key's difference from the line underneath (it rides on a redrawn base) instead "
                              "of replacing the motion around it (absolute, the default)")
    add_key.add_argument("--replace", action="store_true",
                         help="the frame is a key already (a bake took up its keyframe): give it these settings")
    _output(add_key)

    add_wave = sub.add_parser(
        "add-wave", help="a wave curve: make a stroke a wave travelling through a motion's line, and re-bake",
        description="Wave curves (paper Sec. 5.2): the last stroke on a keyframe of a Grease Pencil layer becomes a "
                    "wave layer on top of the motion's stack. Its bends, taken against the line from its start to "
                    "its end, travel through the body line over time and add to the angles of the motion "
                    "underneath (which stays editable: redraw the base and the wave stays). Draw the wave at least "
                    "as long as the body. Then the motion is baked again.")
    _motion_options(add_wave)
    add_wave.add_argument("--stroke", required=True, metavar="GP_OBJECT", help="the Grease Pencil object holding the wave")
    add_wave.add_argument("--layer", metavar="GP_LAYER", help="its layer holding the wave (default: the active one)")
    add_wave.add_argument("--frame", type=int, metavar="FRAME",
                          help="the keyframe the wave is drawn on (default: the layer's only keyframe with a stroke)")
    timing = add_wave.add_mutually_exclusive_group()
    timing.add_argument("--cycles", type=float, metavar="N",
                        help="how many times the wave travels through the body over the motion's range (default 1)")
    timing.add_argument("--frames-per-cycle", type=float, metavar="P",
                        help="or: the frames it takes to travel through once")
    add_wave.add_argument("--travel", choices=("head-to-tail", "tail-to-head"), default="head-to-tail",
                          help="the way it travels: from the body line's From end to its To end (default), or back")
    add_wave.add_argument("--amplitude", type=float, default=1.0, metavar="X",
                          help="the scale of its angles (default 1: as drawn; 0 none; negative mirrored)")
    add_wave.add_argument("--interval", metavar="A:B", type=_interval,
                          help="the frames it applies over (default: the motion's whole range)")
    add_wave.add_argument("--ease", type=float, default=0.0, metavar="FRAMES",
                          help="with --interval: frames over which it fades in at A and out at B (default 0)")
    add_wave.add_argument("--replace", action="store_true",
                          help="the motion has a wave on that Grease Pencil layer already: give it these settings")
    _output(add_wave)

    add_twist = sub.add_parser(
        "add-twist", help="twist with the two cans: roll the body line's bones about their axes, and re-bake",
        description="Twist (paper Sec. 5.3): cans on the body line, each at a place S (0 at its From end, 1 at its To "
                    "end) and a frame, with a roll in degrees. The twist is interpolated between the cans along the "
                    "line and over time (cubic Hermite, Catmull-Rom tangents) and applied after the match: each bone "
                    "rolls about its own axis by the twist at its middle, the joints staying where they were, while "
                    "whatever hangs off the line turns with it. The cans go on the motion's twist layer (made on top "
                    "of its stack when missing; a can at the same place and frame is replaced). Then the motion is "
                    "baked again.")
    _motion_options(add_twist)
    add_twist.add_argument("--at", required=True, action="append", type=_can, metavar="S@FRAME:DEGREES",
                           help="a can: e.g. 0.5@24:90 rolls the line's middle by 90 degrees at frame 24; "
                                "0.5@curve=0.3:90 when the body's middle passes the point 30%% along the space-time "
                                "curve (repeat --at for more cans)")
    add_twist.add_argument("--layer", default="Twist", metavar="NAME", help="the twist layer (default: Twist)")
    _output(add_twist)

    add_secondary = sub.add_parser(
        "add-secondary", help="a secondary line: another body line driven by key lines from its own view, baked with "
                              "the motion",
        description="Secondary lines (paper Sec. 5.4): a second body line of the same armature (a wing, the tail, the "
                    "neck and head), driven by key lines drawn on a Grease Pencil layer of its own (one per keyframe), "
                    "seen through a camera of its own, over the motion's frames and synchronised with it (its keys' "
                    "times are the motion's frames); it can loop. It becomes a layer of the motion and is baked with "
                    "it, after it (a line hanging off the body moves with it). With --continues it has no strokes of "
                    "its own: it continues the motion's line behind it along the motion's space-time curve, later "
                    "in time (a tail behind the spine).")
    _motion_options(add_secondary)
    add_secondary.add_argument("--chain", required=True, type=_chain, metavar="FROM:TO",
                               help="the secondary body line's two end bones")
    add_secondary.add_argument("--stroke", metavar="GP_OBJECT",
                               help="the Grease Pencil object holding its key lines (needed unless --continues)")
    add_secondary.add_argument("--continues", action="store_true",
                               help="continue the motion's line behind it along the motion's space-time curve, later "
                                    "in time (a tail behind the spine): no --stroke, --camera or --loop")
    add_secondary.add_argument("--layer", metavar="GP_LAYER", help="its layer of key lines (default: the active one)")
    add_secondary.add_argument("--camera", metavar="CAMERA", default="",
                               help="the camera its key lines are drawn through (default: the motion's)")
    add_secondary.add_argument("--loop", type=_number(0.0), default=0.0, metavar="FRAMES",
                               help="repeat its key lines every FRAMES frames, smoothly across the seam (a flap)")
    add_secondary.add_argument("--follow-body", action="store_true",
                               help="its key lines are drawn relative to what it hangs from and travel with it (a "
                                    "flap that loops on a flying body); default: they stay where drawn in the view")
    add_secondary.add_argument("--wins", choices=("main", "secondary"), default="",
                               help="which line keys the bones both drive (needed when they share bones)")
    add_secondary.add_argument("--mirror", action="store_true",
                               help="also key its mirror line (the .L/.R bones opposite), mirrored across the "
                                    "armature's X axis: the second wing from the first")
    add_secondary.add_argument("--name", metavar="NAME", help="the layer's name (default: after its body line)")
    add_secondary.add_argument("--replace", action="store_true", help="give a secondary layer of that name this line")
    _output(add_secondary)

    copy = sub.add_parser(
        "copy-motion", help="copy a motion to another armature and body line, and bake it there",
        description="One motion, any character: a stored motion is copied, with its layers, settings and strokes (the "
                    "Grease Pencil objects it refers to are copied, so the two motions evolve apart), to another "
                    "armature's body line, and baked there.")
    _motion_options(copy)
    copy.add_argument("--to-armature", required=True, metavar="ARMATURE", help="the armature to copy it to")
    copy.add_argument("--chain", required=True, metavar="FROM_BONE:TO_BONE", type=_chain,
                      help="the body line there")
    copy.add_argument("--name", metavar="NAME", help="the copy's name (default: after its body line)")
    copy.add_argument("--share-strokes", action="store_true",
                      help="refer to the same strokes instead of copies (redrawing them changes both motions)")
    copy.add_argument("--replace", action="store_true", help="replace a motion of that name there")
    _output(copy)

    listing = sub.add_parser("list", help="every motion of the file, with its layers and settings",
                             description="Print every motion of the file: armature, body line, camera, frames, "
                                         "settings, and its layers (kind, strokes, muted, over-sketched keys).")
    listing.add_argument("--json", action="store_true", help="print JSON instead of text")

    layer = sub.add_parser(
        "layer", help="mute, unmute, rename, move or remove a layer of a motion (and re-bake)",
        description="Edit one layer of a stored motion, then bake the motion again (unless --no-bake). The base stays "
                    "first: it cannot be muted, moved or removed (see set-base).")
    _motion_options(layer)
    layer.add_argument("--layer", required=True, metavar="LAYER", help="the motion's layer (see list)")
    mute = layer.add_mutually_exclusive_group()
    mute.add_argument("--mute", action="store_const", const=True, dest="mute", help="mute it: it does not apply")
    mute.add_argument("--unmute", action="store_const", const=False, dest="mute", help="unmute it")
    layer.add_argument("--rename", metavar="NEW", help="rename it")
    layer.add_argument("--move", metavar="up|down|N",
                       help="move it up or down the stack, or to place N (1 is just above the base)")
    layer.add_argument("--remove", action="store_true", help="remove it from the motion (its strokes stay)")
    layer.add_argument("--no-bake", action="store_true", help="only edit the motion; bake later with rebake")
    _output(layer)

    set_base = sub.add_parser(
        "set-base", help="replace a motion's base with another stroke or key lines (and re-bake)",
        description="Replace the base of a stored motion: the last stroke of a Grease Pencil layer's keyframe (a "
                    "space-time curve) or the layer's key lines. The layers above the base stay and apply on the new "
                    "one.")
    _motion_options(set_base)
    set_base.add_argument("--stroke", required=True, metavar="GP_OBJECT", help="the Grease Pencil object")
    set_base.add_argument("--layer", metavar="GP_LAYER", help="its layer (default: the active one)")
    set_base.add_argument("--frame", type=int, metavar="FRAME",
                          help="the keyframe holding the curve (default: the one shown at the current frame)")
    set_base.add_argument("--lines", choices=("auto", "curve", "keys"), help="what the base strokes are from now on")
    set_base.add_argument("--no-bake", action="store_true", help="only edit the motion; bake later with rebake")
    _output(set_base)

    settings = sub.add_parser(
        "set", help="change a stored motion's settings (and re-bake)",
        description="Change settings of a stored motion (the options left out stay as they are), then bake it again "
                    "(unless --no-bake).")
    _motion_options(settings)
    settings.add_argument("--camera", metavar="CAMERA", help="the camera the strokes are seen through ('' for the "
                                                             "scene's)")
    frames = settings.add_mutually_exclusive_group()
    frames.add_argument("--frames", metavar="START:END", type=_frames, help="the frames to bake (a range of its own)")
    frames.add_argument("--range", choices=("auto", "drawing", "scene", "custom"), dest="range_mode",
                        help="auto: as long as the drawing when it has pen timing, else the scene's range; drawing: "
                             "as long as the drawing; scene: the scene's range; custom: the motion's own frames")
    settings.add_argument("--start", metavar="FRAME", type=int, help="where a motion as long as its drawing starts")
    _setting_options(settings, defaults=None)
    settings.add_argument("--no-bake", action="store_true", help="only edit the motion; bake later with rebake")
    _output(settings)

    remove = sub.add_parser("remove-motion", help="remove a stored motion (its keys stay)",
                            description="Remove a stored motion from its armature. The keys it baked stay.")
    _motion_options(remove)
    _output(remove)
    return parser


SETTINGS = ("lines", "behavior", "timing", "stretch", "max_stretch", "joints", "bone_stretch", "inherit_stretch",
            "keys", "tolerance", "key_span", "speed", "loop", "allow_bones")


def settings_of(args):
    """The bake settings given on the command line, by the Settings' names (None: not given)."""
    out = {name: getattr(args, name, None) for name in SETTINGS}
    if out["allow_bones"] is not None:
        out["allow_bones"] = tuple(out["allow_bones"])
    return out


def parse(argv):
    """Parsed arguments; raises ArgumentError (one line) on bad words. --help raises SystemExit(0)."""
    return build_parser().parse_args(argv)
