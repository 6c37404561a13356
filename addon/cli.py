# SPDX-License-Identifier: GPL-3.0-or-later
"""`blender -b shot.blend --command spacetime_sketch ACTION ...`: for render farms, CI and scripts.

Every command is one of operations.py's, as the panel's buttons are. Exit 0 with one line saying
what was done; exit 1 with one line naming the problem, and nothing written.
"""

import json
import sys

import bpy

from .cli_args import ArgumentError, parse, settings_of
from .errors import BakeError

_handle = None


def _fail(message):
    print(f"spacetime_sketch: error: {message}", file=sys.stderr)
    return 1


def write_report(path, report):
    """Writes the report as JSON, whole or not at all (a temporary file renamed into place)."""
    import os
    import tempfile

    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".spacetime_sketch-", suffix=".json", dir=folder)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(report, f, indent=2)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _save(output):
    """Saves the file (in place, or a copy at output); returns the path, or raises BakeError."""
    # Blender writes to a temporary file and renames it: a failed save leaves the old file whole.
    if output is None:
        result = bpy.ops.wm.save_mainfile()
    else:
        result = bpy.ops.wm.save_as_mainfile(filepath=bpy.path.abspath(output), copy=True)
    if 'FINISHED' not in result:
        raise BakeError(f"could not save {output or bpy.data.filepath}")
    return output or bpy.data.filepath


def _bake(context, args):
    from . import operations
    from_bone, to_bone = args.chain
    settings = settings_of(args)
    settings["allow_bones"] = settings["allow_bones"] or ()
    summary = operations.bake_new(context, args.stroke, args.armature, from_bone, to_bone, camera=args.camera or "",
                                  frames=args.frames, range_mode="scene" if args.scene_range else None,
                                  start=args.start, motion=args.motion, replace_existing=args.replace, **settings)
    return summary.line(), summary.report()


def _rebake(context, args):
    from . import operations, store
    if args.all:
        arms = [operations.armature(args.armature)] if args.armature else store.armatures_with_motions()
        if not arms:
            raise BakeError("the file has no stored motions to bake")
        summaries = operations.rebake_all(context, arms)
        names = ", ".join(repr(a.name) for a in arms)
        # (one line per motion follows the command's line: what a farm's log greps for)
        return f"baked {len(summaries)} motion{'s' if len(summaries) != 1 else ''} of {names}", \
            {"motions": [s.report() for s in summaries]}, [s.line() for s in summaries]
    if not args.armature:
        raise BakeError("rebake --motion NAME needs --armature ARMATURE")
    summary = operations.rebake(context, operations.armature(args.armature), args.motion)
    return summary.line(), summary.report()


def _add_key(context, args):
    from . import operations
    summary = operations.add_key(context, operations.armature(args.armature), args.motion, args.stroke, args.layer,
                                 args.frame, interval=args.interval, time=args.time, relative=args.relative,
                                 replace_existing=args.replace)
    return summary.line(), None


def _add_wave(context, args):
    from . import operations
    summary = operations.add_wave(context, operations.armature(args.armature), args.motion, args.stroke, args.layer,
                                  args.frame, cycles=args.cycles, frames_per_cycle=args.frames_per_cycle,
                                  travel=args.travel, amplitude=args.amplitude, interval=args.interval,
                                  ease=args.ease, replace_existing=args.replace)
    return summary.line(), None


def _add_twist(context, args):
    from . import operations
    summary = operations.add_twist(context, operations.armature(args.armature), args.motion, args.at,
                                   layer_name=args.layer)
    return summary.line(), None


def _add_secondary(context, args):
    from . import operations
    from_bone, to_bone = args.chain
    if not args.continues and not args.stroke:
        raise BakeError("add-secondary needs --stroke (the Grease Pencil object holding its key lines), or "
                        "--continues")
    if args.continues and (args.stroke or args.layer):
        raise BakeError("a continuing line (--continues) follows the motion's own stroke: it takes no --stroke or "
                        "--layer")
    summary = operations.add_secondary(context, operations.armature(args.armature), args.motion, from_bone, to_bone,
                                       args.stroke, args.layer, camera=args.camera, loop=args.loop, wins=args.wins,
                                       layer_name=args.name, replace_existing=args.replace, mirror=args.mirror,
                                       continues=args.continues, follow_body=args.follow_body)
    return summary.line(), None


def _copy(context, args):
    from . import operations
    from_bone, to_bone = args.chain
    summary = operations.copy_motion(context, operations.armature(args.armature), args.motion,
                                     operations.armature(args.to_armature), from_bone, to_bone, new_name=args.name,
                                     share_strokes=args.share_strokes, replace_existing=args.replace)
    return summary.line(), None


def _edited(summary, what):
    return f"{what}; {summary.line()}" if summary is not None else f"{what} (not baked: rebake to bake it)"


def _layer(context, args):
    from . import operations
    move = args.move
    if move is not None and move not in ("up", "down"):
        try:
            move = int(move)
        except ValueError:
            raise BakeError(f"--move takes up, down or a place number, got {args.move!r}") from None
    if args.mute is None and args.rename is None and move is None and not args.remove:
        raise BakeError("say what to do with the layer: --mute, --unmute, --rename, --move or --remove")
    summary = operations.edit_layer(context, operations.armature(args.armature), args.motion, args.layer,
                                    mute=args.mute, rename=args.rename, move=move, remove=args.remove,
                                    bake=not args.no_bake)
    return _edited(summary, f"edited layer {args.layer!r} of motion {args.motion!r}"), None


def _set_base(context, args):
    from . import operations
    summary = operations.set_base(context, operations.armature(args.armature), args.motion, args.stroke, args.layer,
                                  args.frame, lines=args.lines, bake=not args.no_bake)
    return _edited(summary, f"replaced the base of motion {args.motion!r}"), None


def _set(context, args):
    from . import operations
    summary = operations.set_settings(context, operations.armature(args.armature), args.motion,
                                      bake=not args.no_bake, frames=args.frames, range_mode=args.range_mode,
                                      start=args.start,
                                      camera=args.camera, **settings_of(args))
    return _edited(summary, f"changed the settings of motion {args.motion!r}"), None


def _remove(context, args):
    from . import operations
    operations.remove_motion(operations.armature(args.armature), args.motion)
    return f"removed motion {args.motion!r} of {args.armature!r} (its keys stay)", None


def _list(args):
    from . import operations
    motions = operations.listing()
    if args.json:
        print(json.dumps({"motions": motions}, indent=2))
        return 0
    if not motions:
        print("spacetime_sketch: the file has no stored motions")
    for m in motions:
        frames = {"scene": "the scene's range", "custom": f"frames {m.get('frames', [0, 0])[0]}-{m.get('frames', [0, 0])[1]}",
                  "drawing": f"as long as its drawing from frame {m.get('start')}",
                  "auto": f"as long as its drawing (when drawn with a pen) from frame {m.get('start')}"}[m["range"]]
        print(f"{m['armature']}: motion {m['motion']!r}, {m['from']} to {m['to']}, camera "
              f"{m['camera'] or '(the scene’s)'}, {frames}")
        print("  settings: " + ", ".join(f"{k}={v}" for k, v in m["settings"].items()))
        for k, layer in enumerate(m["layers"]):
            mute = " (muted)" if layer["mute"] else ""
            keys = ""
            if "keys" in layer:
                keys = ": keys at " + (", ".join(
                    f"{key['frame']}" + (" relative" if key["relative"] else "")
                    + (" curve-timed" if key["time"] == "curve" else "") for key in layer["keys"]) or "none yet")
            if "cans" in layer:
                keys = ": cans " + (", ".join(f"{c['s']:g}@{c['frame']:g}{' (curve ' + format(c['curve'], 'g') + ')' if 'curve' in c else ''}:{c['degrees']:g}" for c in layer["cans"])
                                    or "none yet")
            if "wave" in layer:
                w = layer["wave"]
                keys = (f": the wave at frame {layer['frame']}, "
                        + (f"{w['cycles']:g} cycles" if w["cycles"] is not None else f"every {w['frames_per_cycle']:g} frames")
                        + f", {w['travel']}, amplitude {w['amplitude']:g}"
                        + (f", frames {w['interval'][0]:g}-{w['interval'][1]:g} eased {w['ease']:g}" if w["interval"] else ""))
            where = f" on {layer['stroke']} / {layer['gp_layer']}" if layer["kind"] != "twist" else ""
            print(f"  {k}. {layer['name']} [{layer['kind']}]{where}{mute}{keys}")
    return 0


COMMANDS = {"bake": _bake, "rebake": _rebake, "add-key": _add_key, "add-wave": _add_wave, "add-twist": _add_twist,
            "add-secondary": _add_secondary, "copy-motion": _copy,
            "layer": _layer,
            "set-base": _set_base, "set": _set, "remove-motion": _remove}


def run(argv):
    try:
        args = parse(argv)
    except ArgumentError as exc:
        return _fail(str(exc))
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    if args.action == "list":
        try:
            return _list(args)
        except BakeError as exc:
            return _fail(str(exc))
    output = args.output
    if output is None and not bpy.data.filepath:
        return _fail("the opened file has never been saved: pass --output OUT.blend")
    try:
        line, report, *details = COMMANDS[args.action](bpy.context, args)
        saved = _save(output)
    except BakeError as exc:
        return _fail(str(exc))
    if getattr(args, "report", None) and report is not None:
        try:
            write_report(bpy.path.abspath(args.report), report)
        except OSError as exc:
            return _fail(f"could not write the report {args.report}: {exc.strerror}")
    print(f"spacetime_sketch: {line}; saved {saved}")
    for detail in (details[0] if details else ()):
        print(f"  {detail}")
    return 0


def register():
    global _handle
    _handle = bpy.utils.register_cli_command("spacetime_sketch", run)


def unregister():
    global _handle
    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None
