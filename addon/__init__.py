# SPDX-License-Identifier: GPL-3.0-or-later
"""Space-Time Sketch: animate a rig from Grease Pencil strokes (lines of action).

Only register()/unregister() touch Blender here; the modules that need no bpy (chain, cli_args,
motion, rig_safety's rules) can be imported and tested on plain Python.

The layers, each its own module: motion (a motion as plain data), store (where the file keeps it),
gather -> the core (spacetime_sketch_native) -> commit (a bake's three steps), operations (everything
a user can do to a motion), and its two faces: ops + ui (the panel) and cli (the command line).
"""

_modules = []


def register():
    from . import cli, framing, gizmos, live, ops, overlay, props, quick, speed_ops, store, ui, watch

    _modules[:] = [store, props, ops, live, watch, quick, framing, speed_ops, ui, gizmos, overlay, cli]
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
    _modules.clear()
