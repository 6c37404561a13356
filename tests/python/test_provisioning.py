"""The Blender provisioning script: idempotent, and a clear one-line stop when it cannot work."""

import os
import shutil
import subprocess
import time

import pytest

from conftest import SOURCE

SCRIPT = os.path.join(SOURCE, "tests", "tools", "provision-root.sh")
CACHE = os.environ.get("STS_CACHE_DIR", "")
needs_root = pytest.mark.skipif(os.geteuid() != 0, reason="provisioning runs as root")


def provision(suite, root, env=None, user=None):
    cmd = ["bash", SCRIPT, suite, str(root)]
    if user is not None:
        cmd = ["setpriv", f"--reuid={user}", f"--regid={user}", "--clear-groups"] + cmd
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, env={**os.environ, **(env or {})})


def last_line(result):
    return result.stderr.strip().splitlines()[-1]


@needs_root
def test_not_root_is_a_clear_error(tmp_path):
    tmp_path.chmod(0o777)
    r = provision("sid", tmp_path / "root", user=65534)
    assert r.returncode == 1
    assert "needs root" in last_line(r) and "BLENDER=" in last_line(r)
    assert not (tmp_path / "root").exists()


@needs_root
def test_no_debootstrap_is_a_clear_error(tmp_path):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool in ("bash", "id", "cat", "dirname", "mkdir", "printf"):
        os.symlink(shutil.which(tool), bin_dir / tool)
    r = provision("sid", tmp_path / "root", env={"PATH": str(bin_dir)})
    assert r.returncode == 1 and "debootstrap is not installed" in last_line(r), r.stderr
    assert not (tmp_path / "root").exists()


@needs_root
@pytest.mark.skipif(shutil.which("debootstrap") is None, reason="debootstrap is not installed")
def test_no_archive_is_a_clear_error_and_leaves_nothing_half_made(tmp_path):
    # Port 9 (discard) on loopback: nothing answers, the download fails at once.
    r = provision("sid", tmp_path / "root", env={"SPACETIME_SKETCH_MIRROR": "http://127.0.0.1:9/debian"})
    assert r.returncode == 1
    assert "debootstrap sid from http://127.0.0.1:9/debian failed" in last_line(r), r.stderr
    assert not (tmp_path / "root").exists() and not (tmp_path / "root.tmp").exists()


@needs_root
@pytest.mark.skipif(not CACHE or not os.path.exists(os.path.join(CACHE, "roots", "sid", ".spacetime-sketch-provisioned")),
                    reason="no provisioned sid root in STS_CACHE_DIR")
def test_a_provisioned_root_is_reused_at_once():
    started = time.monotonic()
    r = provision("sid", os.path.join(CACHE, "roots", "sid"))
    assert r.returncode == 0 and "reusing" in last_line(r)
    assert time.monotonic() - started < 10
