# SPDX-License-Identifier: GPL-3.0-or-later
"""`blender -b shot.blend --command spacetime_sketch bake ...`: for render farms and CI.

Exit 0 with one summary line; exit 1 with one line naming the problem, and nothing written.
"""

import sys

import bpy

from .cli_args import ArgumentError, parse
from .errors import BakeError

_handle = None


def _fail(message):
    print(f"spacetime_sketch: error: {message}", file=sys.stderr)
    return 1


def write_report(path, report):
    """Writes the report as JSON, whole or not at all (a temporary file renamed into place)."""
    import json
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


def run(argv):
    try:
        args = parse(argv)
    except ArgumentError as exc:
        return _fail(str(exc))
    except SystemExit as exc:  # --help
        return int(exc.code or 0)

    from .bake import BakeRequest, bake

    output = args.output
    if output is None and not bpy.data.filepath:
        return _fail("the opened file has never been saved: pass --output OUT.blend")
    root, tip = args.chain
    request = BakeRequest(stroke=args.stroke, armature=args.armature, root=root, tip=tip,
                          camera=args.camera or "", frames=args.frames, timing=args.timing, lines=args.lines,
                          stretch=args.stretch, max_stretch=args.max_stretch, behavior=args.behavior,
                          joints=args.joints, stretch_mode=args.bone_stretch, inherit_stretch=args.inherit_stretch,
                          keys="sparse" if args.keys == "sparse" else "dense", tolerance=args.tolerance,
                          allow_bones=tuple(args.allow_bones))
    try:
        summary = bake(bpy.context, request)
    except BakeError as exc:
        return _fail(str(exc))
    # Blender writes to a temporary file and renames it: a failed save leaves the old file whole.
    if output is None:
        result = bpy.ops.wm.save_mainfile()
    else:
        result = bpy.ops.wm.save_as_mainfile(filepath=bpy.path.abspath(output), copy=True)
    if 'FINISHED' not in result:
        return _fail(f"could not save {output or bpy.data.filepath}")
    if args.report:
        try:
            write_report(bpy.path.abspath(args.report), summary.report())
        except OSError as exc:
            return _fail(f"could not write the report {args.report}: {exc.strerror}")
    print(f"spacetime_sketch: {summary.line()}; saved {output or bpy.data.filepath}")
    return 0


def register():
    global _handle
    _handle = bpy.utils.register_cli_command("spacetime_sketch", run)


def unregister():
    global _handle
    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None
