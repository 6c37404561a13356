# Runs one test file with pytest inside Blender's full GUI (under Xvfb), once the window is up:
#   xvfb-run -a blender -P tests/blender/run_gui.py -- tests/blender/gui_test_x.py
# For what background mode lacks: the undo stack, the sidebar panel in a real 3D view.
import os
import sys

import bpy

args = sys.argv[sys.argv.index("--") + 1:]
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def _run():
    import pytest
    try:
        rc = pytest.main(["-q", "-p", "no:cacheprovider", "-o", "console_output_style=classic", *args])
    except BaseException:  # report anything and leave: a GUI left open would hang the test
        import traceback
        traceback.print_exc()
        rc = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(int(rc))


bpy.app.timers.register(_run, first_interval=2.0)
