#!/usr/bin/env bash
# What the build needs on a Debian 12 (bookworm) host, from Debian's archive: the toolchain,
# Eigen, pybind11, GoogleTest, pytest and numpy for the host's Python 3.11, scikit-build-core
# (bookworm-backports) for the cp311 wheel, and debootstrap for the Blender roots.
#
#   host-deps.sh             installs what is missing (as root); idempotent
#   host-deps.sh --missing   prints the missing packages, one line (nothing when all are there)
#   host-deps.sh --core ...  the same for the core and its tests alone (no Python, no Blender)
#
# The configure step (CMakeLists.txt) runs this itself: `cmake --workflow --preset test` on a fresh
# machine needs nothing installed by hand. bookworm-backports is added from the machine's own apt
# sources (tests/tools/debian-mirror.sh), never from an address written here.
set -euo pipefail
say() { printf 'host-deps: %s\n' "$*" >&2; }
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
mode=install
core=false
for arg in "$@"; do
    case $arg in
        --missing) mode=missing ;;
        --core) core=true ;;
        *) say "error: unknown argument $arg (use --missing, --core)"; exit 2 ;;
    esac
done
if $core; then
    packages=(g++ cmake make libeigen3-dev libgtest-dev)
    backports=()
else
    packages=(g++ cmake make ninja-build git libeigen3-dev pybind11-dev python3-pybind11 python3-dev
              libgtest-dev python3-pytest python3-numpy python3-build python3-wheel debootstrap util-linux)
    backports=(python3-scikit-build-core)
fi
missing=()
for p in "${packages[@]}" "${backports[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing+=("$p")
done
if [[ $mode == missing ]]; then
    [[ ${#missing[@]} -eq 0 ]] || printf '%s\n' "${missing[*]}"
    exit 0
fi
if [[ ${#missing[@]} -eq 0 ]]; then
    say "all present"
    exit 0
fi
[[ $(id -u) -eq 0 ]] || { say "error: missing Debian packages ${missing[*]}: run as root to install them (sudo bash tests/tools/host-deps.sh)"; exit 1; }
needs_backports=false
for p in "${backports[@]}"; do [[ " ${missing[*]} " == *" $p "* ]] && needs_backports=true; done
# (apt's configuration directory: SPACETIME_SKETCH_APT_DIR only for the tests, which give a scratch one)
apt_dir=${SPACETIME_SKETCH_APT_DIR:-/etc/apt}
if $needs_backports && ! grep -rqs "bookworm-backports" "$apt_dir/sources.list" "$apt_dir/sources.list.d/"; then
    mirror=$("$here/debian-mirror.sh")
    [[ -n "$mirror" ]] || { say "error: apt names no Debian archive for this machine, so bookworm-backports (for ${backports[*]}) cannot be added; add it to apt's sources, or set SPACETIME_SKETCH_MIRROR"; exit 1; }
    say "adding bookworm-backports from $mirror to apt's sources"
    cat >"$apt_dir/sources.list.d/spacetime-sketch-backports.sources" <<SRC
Types: deb
URIs: $mirror
Suites: bookworm-backports
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SRC
fi
say "installing ${missing[*]}"
apt-get update -qq || { say "error: apt-get update failed (is the Debian archive reachable?)"; exit 1; }
plain=$(printf '%s\n' "${missing[@]}" | grep -vxF -f <(printf '%s\n' "${backports[@]}" "") || true)
if [[ -n "$plain" ]]; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $plain >/dev/null \
        || { say "error: installing $plain failed"; exit 1; }
fi
backport_missing=$(printf '%s\n' "${missing[@]}" | grep -xF -f <(printf '%s\n' "${backports[@]}" "") || true)
if [[ -n "$backport_missing" ]]; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends -t bookworm-backports \
        $backport_missing >/dev/null || { say "error: installing $backport_missing from bookworm-backports failed"; exit 1; }
fi
say "done"
