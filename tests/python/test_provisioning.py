"""The Blender provisioning script: idempotent, and a clear one-line stop when it cannot work."""

import os
import shutil
import subprocess
import time

import pytest

from conftest import SOURCE

TOOLS = os.path.join(SOURCE, "tests", "tools")
SCRIPT = os.path.join(TOOLS, "provision-root.sh")
CACHE = os.environ.get("STS_CACHE_DIR", "")
needs_root = pytest.mark.skipif(os.geteuid() != 0, reason="provisioning runs as root")


def provision(suite, root, env=None, user=None, script=SCRIPT):
    cmd = ["bash", str(script), suite, str(root)]
    if user is not None:
        cmd = ["setpriv", f"--reuid={user}", f"--regid={user}", "--clear-groups"] + cmd
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, env={**os.environ, **(env or {})})


def last_line(result):
    return result.stderr.strip().splitlines()[-1]


@needs_root
def test_not_root_is_a_clear_error(tmp_path):
    # The scripts run as user nobody from a copy it can read (a checkout under /root is not, nor is
    # pytest's own tmp_path): a folder of its own under /tmp.
    import tempfile
    place = tempfile.mkdtemp(prefix="sts-nobody-", dir="/tmp")
    try:
        os.chmod(place, 0o777)
        for name in ("provision-root.sh", "debian-mirror.sh"):
            shutil.copy(os.path.join(TOOLS, name), os.path.join(place, name))
            os.chmod(os.path.join(place, name), 0o755)
        r = provision("sid", os.path.join(place, "root"), user=65534,
                      script=os.path.join(place, "provision-root.sh"))
        assert not os.path.exists(os.path.join(place, "root"))
    finally:
        shutil.rmtree(place)
    assert r.returncode == 1
    assert "needs root" in last_line(r) and "BLENDER=" in last_line(r)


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


# --- The clean-machine test's own stops (the run itself: `cmake --build build --target clean-machine`) --

CLEAN = os.path.join(TOOLS, "clean-machine.sh")


def test_the_clean_machine_does_not_run_inside_itself(tmp_path):
    # A missing source dir too: should the guard go, the run still stops at once.
    r = subprocess.run(["bash", CLEAN, str(tmp_path / "nothing")], capture_output=True, text=True, timeout=60,
                       env={**os.environ, "STS_CLEAN_MACHINE": "1"})
    assert r.returncode == 1 and "not running it again in itself" in last_line(r), r.stderr


@needs_root
def test_the_clean_machine_not_as_root_is_a_clear_error():
    import tempfile
    place = tempfile.mkdtemp(prefix="sts-nobody-", dir="/tmp")
    try:
        os.chmod(place, 0o777)
        shutil.copy(CLEAN, os.path.join(place, "clean-machine.sh"))
        r = subprocess.run(["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", "bash",
                            os.path.join(place, "clean-machine.sh"), os.path.join(place, "nothing")],
                           capture_output=True, text=True, timeout=60,
                           env={k: v for k, v in os.environ.items() if k != "STS_CLEAN_MACHINE"})
    finally:
        shutil.rmtree(place)
    assert r.returncode == 1 and "needs root" in last_line(r), r.stderr


# --- The host's packages: what the configure step sees missing, and says or installs -----------------

def fake_tools(tmp_path, installed, uid=0, policy=""):
    """A bin directory whose dpkg-query knows only `installed`, whose id -u says `uid` and whose
    apt-cache policy prints `policy` (the rest of PATH as it is)."""
    bin_dir = tmp_path / "fakebin"
    bin_dir.mkdir()
    (bin_dir / "dpkg-query").write_text(
        "#!/bin/sh\nfor p; do :; done\ncase \" " + " ".join(installed) + " \" in *\" $p \"*) "
        "printf 'install ok installed';; *) exit 1;; esac\n")
    (bin_dir / "id").write_text(f"#!/bin/sh\necho {uid}\n")
    (bin_dir / "apt-cache").write_text("#!/bin/sh\ncat <<'EOF'\n" + policy + "\nEOF\n")
    for tool in bin_dir.iterdir():
        tool.chmod(0o755)
    return {"PATH": f"{bin_dir}:{os.environ['PATH']}"}


def host_deps(*args, env):
    return subprocess.run(["bash", os.path.join(TOOLS, "host-deps.sh"), *args], capture_output=True, text=True,
                          timeout=60, env={**os.environ, **env})


def test_missing_host_packages_are_listed(tmp_path):
    env = fake_tools(tmp_path, installed=["g++", "cmake", "make", "libgtest-dev"])
    r = host_deps("--missing", "--core", env=env)
    assert r.returncode == 0 and r.stdout.split() == ["libeigen3-dev"]
    r = host_deps("--missing", env=env)
    missing = r.stdout.split()
    assert "libeigen3-dev" in missing and "python3-scikit-build-core" in missing and "cmake" not in missing


def test_missing_host_packages_without_root_stop_with_one_line(tmp_path):
    env = fake_tools(tmp_path, installed=["g++", "cmake", "make"], uid=1000)
    r = host_deps("--core", env=env)
    assert r.returncode == 1
    (line,) = r.stderr.strip().splitlines()
    assert "missing Debian packages libeigen3-dev libgtest-dev" in line and "sudo bash tests/tools/host-deps.sh" in line


def test_the_configure_step_names_the_missing_packages_and_how_to_install_them(tmp_path):
    """The first of the README's two commands on a machine without Eigen: the configure stops at once
    with one line naming the packages and the command (as root it would install them itself)."""
    env = fake_tools(tmp_path, installed=["g++", "cmake", "make", "libgtest-dev"], uid=1000)
    import shutil as _shutil
    if _shutil.which("cmake") is None:
        pytest.skip("no cmake")
    with open("/etc/os-release") as f:
        if "VERSION_CODENAME=bookworm" not in f.read():
            pytest.skip("the package list is Debian 12's")
    r = subprocess.run(["cmake", "-S", SOURCE, "-B", str(tmp_path / "build"), "-DSTS_BLENDER=OFF",
                        "-DSTS_BUILD_PYTHON=OFF"], capture_output=True, text=True, timeout=120,
                       env={**os.environ, **env})
    assert r.returncode != 0
    assert "missing Debian packages: libeigen3-dev; install them as root with " \
           "`sudo bash tests/tools/host-deps.sh --core`" in " ".join(r.stderr.split()), r.stderr
    assert "Could not find a package configuration file" not in r.stderr


def test_the_archive_comes_from_the_machines_apt_sources(tmp_path):
    policy = (" 500 http://mirror.example/debian-security bookworm-security/main amd64 Packages\n"
              " 500 http://mirror.example/debian bookworm/main amd64 Packages\n"
              " 100 http://mirror.example/debian bookworm-backports/main amd64 Packages")
    env = fake_tools(tmp_path, installed=[], policy=policy)
    run = lambda e: subprocess.run(["bash", os.path.join(TOOLS, "debian-mirror.sh")], capture_output=True,  # noqa: E731
                                   text=True, timeout=30, env={**os.environ, **e})
    with open("/etc/os-release") as f:
        bookworm = "VERSION_CODENAME=bookworm" in f.read()
    if bookworm:
        assert run(env).stdout.strip() == "http://mirror.example/debian"
    assert run({**env, "SPACETIME_SKETCH_MIRROR": "http://other/debian"}).stdout.strip() == "http://other/debian"
    # No archive named: nothing (debootstrap's own default then).
    empty = fake_tools(tmp_path / "x", installed=[], policy="") if (tmp_path / "x").mkdir() is None else None
    assert run(empty).stdout.strip() == ""


def test_no_archive_address_is_written_in_the_repository():
    for folder, _, files in os.walk(os.path.join(SOURCE, "tests", "tools")):
        for name in files:
            with open(os.path.join(folder, name)) as f:
                assert "deb.debian.org" not in f.read(), name
