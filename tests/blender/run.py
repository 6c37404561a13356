# Runs one test file with pytest inside Blender:
#   blender -b --python-exit-code 1 -P tests/blender/run.py -- tests/blender/test_x.py [pytest args]
# The extension must be installed and enabled in BLENDER_USER_RESOURCES (see install_extension.cmake);
# the tests use it from there, never from the source tree.
import os
import sys

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
if not args:
    print("usage: blender -b -P run.py -- TEST_FILE [pytest args]", file=sys.stderr)
    sys.exit(2)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # blender_util for the tests
try:
    import pytest
except ImportError:
    print("run.py: pytest is not importable in this Blender's Python; install it there "
          "(Debian's Blender uses the system Python: apt-get install python3-pytest)", file=sys.stderr)
    sys.exit(1)
sys.exit(pytest.main(["-q", "-p", "no:cacheprovider", "-o", "console_output_style=classic", *args]))
