# SPDX-License-Identifier: GPL-3.0-or-later
"""Space-Time Sketch: animate a rig from Grease Pencil strokes (lines of action).

Only register()/unregister() touch Blender here; the modules that need no bpy (chain, cli_args)
can be imported and tested on plain Python.
"""

_modules = []


def register():
    from . import cli, ops, props, ui

    _modules[:] = [props, ops, ui, cli]
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
    _modules.clear()
