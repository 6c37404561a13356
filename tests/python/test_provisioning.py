"""The Blender provisioning script: idempotent, and a clear one-line stop when it cannot work."""

import os
import re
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
    assert run({**env, "SPACETIME_SKETCH_MIRROR": "http://other.example/debian"}).stdout.strip() == \
        "http://other.example/debian"
    # No archive named: nothing (debootstrap's own default then).
    empty = fake_tools(tmp_path / "x", installed=[], policy="") if (tmp_path / "x").mkdir() is None else None
    assert run(empty).stdout.strip() == ""


def fake_apt(tmp_path, installed, sources):
    """fake_tools() with an apt-get that only logs its arguments (one line a call, with
    DEBIAN_FRONTEND) to apt.log, and a stand-in for /etc/apt (sources.list.d/ holding `sources`:
    {file name: text}). Returns (env, log, etc_apt)."""
    policy = f" 500 http://mirror.example/debian {_codename()}/main amd64 Packages"
    env = fake_tools(tmp_path, installed=installed, policy=policy)
    log = tmp_path / "apt.log"
    log.touch()
    apt_get = tmp_path / "fakebin" / "apt-get"
    apt_get.write_text(f'#!/bin/sh\nprintf "%s\\n" "$* (DEBIAN_FRONTEND=$DEBIAN_FRONTEND)" >>"{log}"\n')
    apt_get.chmod(0o755)
    etc_apt = tmp_path / "etc-apt"
    (etc_apt / "sources.list.d").mkdir(parents=True)
    for name, text in sources.items():
        (etc_apt / "sources.list.d" / name).write_text(text)
    return env, log, etc_apt


def _codename():
    with open("/etc/os-release") as f:
        return next((line.split("=", 1)[1].strip().strip('"') for line in f if line.startswith("VERSION_CODENAME=")),
                    "")


def host_deps_as_root(etc_apt, *args, env):
    """host-deps.sh run as root with `etc_apt` as apt's configuration directory
    (SPACETIME_SKETCH_APT_DIR): what it writes to apt's sources lands there; the machine's own
    /etc/apt is never touched. (A private mount namespace over /etc/apt failed inside the toolchain
    tests' chroots: no mount propagation there. Without the caller's DEBIAN_FRONTEND and
    SPACETIME_SKETCH_MIRROR: the script's own choices are seen.)"""
    script = os.path.join(TOOLS, "host-deps.sh")
    return subprocess.run(["bash", script, *args], capture_output=True, text=True, timeout=60,
                          env={**{k: v for k, v in os.environ.items()
                                  if k not in ("DEBIAN_FRONTEND", "SPACETIME_SKETCH_MIRROR")},
                               "SPACETIME_SKETCH_APT_DIR": str(etc_apt), **env})


def _etc_apt_now():
    return sorted((e.name, e.stat().st_mtime_ns) for e in os.scandir("/etc/apt/sources.list.d")) \
        if os.path.isdir("/etc/apt/sources.list.d") else []


BOOKWORM_SOURCES = {"debian.sources": "Types: deb\nURIs: http://mirror.example/debian\nSuites: bookworm\n"
                                      "Components: main\n"}


@needs_root
def test_as_root_the_missing_packages_are_installed_with_apt_get(tmp_path):
    """The configure step's install path (host-deps.sh as root, what tests/tools/host_deps.cmake runs):
    apt-get update, then apt-get install of exactly the missing packages, without recommends, non
    interactive; nothing really installed (apt-get and dpkg-query are stand-ins)."""
    before = _etc_apt_now()
    env, log, etc_apt = fake_apt(tmp_path, installed=["g++", "cmake", "make"], sources=BOOKWORM_SOURCES)
    r = host_deps_as_root(etc_apt, "--core", env=env)
    assert r.returncode == 0, r.stderr
    assert log.read_text().splitlines() == [
        "update -qq (DEBIAN_FRONTEND=)",
        "install -y -qq --no-install-recommends libeigen3-dev libgtest-dev (DEBIAN_FRONTEND=noninteractive)"]
    assert "installing libeigen3-dev libgtest-dev" in r.stderr
    # The core alone needs nothing from bookworm-backports: apt's sources left alone.
    assert sorted(p.name for p in (etc_apt / "sources.list.d").iterdir()) == ["debian.sources"]
    assert _etc_apt_now() == before


@needs_root
def test_as_root_bookworm_backports_is_added_from_the_machines_own_archive(tmp_path):
    """scikit-build-core missing and apt's sources without bookworm-backports: it is added (the archive
    apt already uses, from apt-cache policy), then the plain packages and the backport installed
    in two calls, the backport with -t bookworm-backports."""
    before = _etc_apt_now()
    (tmp_path / "all").mkdir()
    packages = host_deps("--missing", env=fake_tools(tmp_path / "all", installed=[]))
    every = packages.stdout.split()
    assert "python3-scikit-build-core" in every and "libeigen3-dev" in every, packages
    installed = [p for p in every if p not in ("libeigen3-dev", "debootstrap", "python3-scikit-build-core")]
    env, log, etc_apt = fake_apt(tmp_path, installed=installed, sources=BOOKWORM_SOURCES)
    r = host_deps_as_root(etc_apt, env=env)
    assert r.returncode == 0, r.stderr
    added = etc_apt / "sources.list.d" / "spacetime-sketch-backports.sources"
    assert added.read_text().split("\n")[:4] == ["Types: deb", "URIs: http://mirror.example/debian",
                                                 "Suites: bookworm-backports", "Components: main"]
    assert "adding bookworm-backports from http://mirror.example/debian" in r.stderr
    assert log.read_text().splitlines() == [
        "update -qq (DEBIAN_FRONTEND=)",
        "install -y -qq --no-install-recommends libeigen3-dev debootstrap (DEBIAN_FRONTEND=noninteractive)",
        "install -y -qq --no-install-recommends -t bookworm-backports python3-scikit-build-core "
        "(DEBIAN_FRONTEND=noninteractive)"]
    # Already in apt's sources: not added again.
    added.unlink()
    (etc_apt / "sources.list.d" / "backports.sources").write_text(
        "Types: deb\nURIs: http://mirror.example/debian\nSuites: bookworm-backports\nComponents: main\n")
    log.write_text("")
    r = host_deps_as_root(etc_apt, env=env)
    assert r.returncode == 0 and not added.exists(), r.stderr
    calls = log.read_text().splitlines()
    assert len(calls) == 3 and "-t bookworm-backports python3-scikit-build-core" in calls[2], calls
    # And apt names no archive: one line saying so, nothing installed.
    (tmp_path / "none").mkdir()
    env, log, etc_apt = fake_apt(tmp_path / "none", installed=installed, sources={})
    (tmp_path / "none" / "fakebin" / "apt-cache").write_text("#!/bin/sh\n")
    r = host_deps_as_root(etc_apt, env=env)
    assert r.returncode == 1 and log.read_text() == "", r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert "apt names no Debian archive for this machine, so bookworm-backports" in line
    assert _etc_apt_now() == before  # the machine's own sources untouched


# Debian's archive hosts, and any http(s) address with "debian" in it, but for the hosts reserved for
# examples and tests (RFC 2606 and 6761: .example, .invalid, .test, localhost, loopback): how these
# tests name a fake archive.
ARCHIVE_HOSTS = re.compile(r"\b(?:deb|security|snapshot|archive|httpredir|ftp(?:\.[a-z0-9-]+)?)\.debian\.org\b",
                           re.I)
DEBIAN_URLS = re.compile(r"\bhttps?://([^/\s'\"`<>()]+)[^\s'\"`<>()]*debian", re.I)
RESERVED_HOSTS = re.compile(
    r"^(?:localhost|127(?:\.\d+){3}|\[::1\]|[^:]*\.(?:example|invalid|test|localhost))(?::\d+)?$", re.I)


def archive_addresses(text):
    """The Debian archive addresses written in a text."""
    found = [m.group(0) for m in ARCHIVE_HOSTS.finditer(text)]
    return found + [m.group(0) for m in DEBIAN_URLS.finditer(text) if not RESERVED_HOSTS.match(m.group(1))]


def tracked_files():
    """The repository's tracked files (git ls-files), or, where git cannot list them (no git in
    the toolchain tests' roots; a copy without a repository), every file but the build trees."""
    try:
        r = subprocess.run(["git", "-c", f"safe.directory={SOURCE}", "-C", SOURCE, "ls-files", "-z"],
                           capture_output=True, timeout=60)
    except FileNotFoundError:  # (no git)
        r = None
    if r is not None and r.returncode == 0 and r.stdout:
        return [p for p in r.stdout.decode().split("\0") if p and os.path.isfile(os.path.join(SOURCE, p))]
    out = []  # (no git, as in the toolchain tests' roots, or no repository: the files there, git's own aside)
    for folder, dirs, files in os.walk(SOURCE):
        top = os.path.relpath(folder, SOURCE) == "."
        dirs[:] = [d for d in dirs if not (top and d.startswith("build"))
                   and d not in ("__pycache__", ".pytest_cache", ".git")]
        out += [os.path.relpath(os.path.join(folder, name), SOURCE) for name in files]
    return out


def test_the_archive_patterns_catch_debians_archives():
    known = [a.format(http="http", debian="debian.org") for a in (
        "{http}://deb.{debian}/debian", "{http}s://deb.{debian}/debian-security", "{http}://security.{debian}",
        "ftp.us.{debian}", "{http}://ftp.{debian}/debian", "{http}://snapshot.{debian}/archive/debian/20250101T000000Z",
        "{http}://archive.{debian}/debian", "{http}://mirrors.kernel.org/debian/", "{http}s://mirror.one.com/debian")]
    for address in known:
        assert archive_addresses(f"URIs: {address} bookworm main"), address
    for address in ("http://mirror.example/debian", "http://127.0.0.1:9/debian", "http://other.example/debian",
                    "debian-mirror.sh", "Debian 12 (bookworm)"):
        assert not archive_addresses(address), address


def test_no_archive_address_is_written_in_the_repository():
    files = tracked_files()
    assert any(p.endswith("tests/tools/host-deps.sh") for p in files) and len(files) > 100, len(files)
    found = {}
    for path in files:
        with open(os.path.join(SOURCE, path), "rb") as f:
            data = f.read()
        if b"\0" in data:
            continue  # (a binary file: an image)
        hits = archive_addresses(data.decode("utf-8", "replace"))
        if hits:
            found[path] = hits
    assert not found, found
