#!/usr/bin/env bash
# Provision a Debian root (debootstrap) holding a modern Blender and the toolchain that builds
# the native module for that Blender's Python.
#
#   provision-root.sh SUITE ROOT_DIR
#
# SUITE is a Debian suite (sid: Blender 5.2.2 LTS, trixie: Blender 4.3.2). ROOT_DIR lives in a
# cache outside the checkout. Idempotent: a finished root (marker file with the packages installed)
# holding every package wanted is reused as it is; an unfinished one is completed; a root missing
# some gets them. Every step says what it does; failures stop with one clear line.
set -euo pipefail

suite=${1:?usage: provision-root.sh SUITE ROOT_DIR}
root=${2:?usage: provision-root.sh SUITE ROOT_DIR}
# The archive: SPACETIME_SKETCH_MIRROR, else the one this machine's apt uses, else debootstrap's own
# default (no address is written in the repository).
mirror=$("$(dirname "${BASH_SOURCE[0]}")/debian-mirror.sh" || true)

# Packages inside the root: Blender and what its extension CLI needs (bl_pkg imports cattr and
# requests), the toolchain for the cp3xx wheel, Mesa for rendering the demo PNG, and Xvfb (with
# xdotool, to drive a pen and click, and ImageMagick's import, for screenshots) for the tests in the full GUI.
packages=(blender python3-cattr python3-requests
          g++ cmake make ninja-build pybind11-dev python3-pybind11 python3-dev libeigen3-dev
          libgtest-dev python3-pytest python3-numpy python3-scikit-build-core python3-build
          python3-wheel xvfb xauth xdotool imagemagick
          libegl1 libgl1 libglx0 libopengl0 libgles2 libgl1-mesa-dri libegl-mesa0 libglx-mesa0)
marker="$root/.spacetime-sketch-provisioned"
want="$(printf '%s\n' "${packages[@]}")"

say() { printf 'provision[%s]: %s\n' "$suite" "$*" >&2; }
die() { printf 'provision[%s]: error: %s\n' "$suite" "$*" >&2; exit 1; }

# The marker lists the packages installed so far (checkouts sharing the cache may want different
# lists): a root holding every package wanted here is reused as it is.
missing() { [[ -f "$marker" ]] || { echo "$want"; return; }; comm -23 <(sort -u <<<"$want") <(sort -u "$marker"); }
if [[ -z "$(missing)" ]]; then
    say "reusing $root"
    exit 0
fi

[[ $(id -u) -eq 0 ]] || die "provisioning a Debian root needs root (debootstrap, chroot); run as root or pass BLENDER=/path/to/blender"
command -v debootstrap >/dev/null || die "debootstrap is not installed (apt-get install debootstrap), or pass BLENDER=/path/to/blender"
command -v unshare >/dev/null || die "unshare (util-linux) is not installed"

apt_opts=(-o Acquire::Check-Valid-Until=false -o Acquire::Retries=3 -o Dpkg::Use-Pty=0)
in_root() {  # run a command in the root inside a private mount namespace (no mounts left behind)
    unshare --mount --propagation private -- bash -c '
        root=$1; shift
        mount -t proc proc "$root/proc"
        mount --rbind /dev "$root/dev"
        exec chroot "$root" "$@"' _ "$root" "$@"
}

mkdir -p "$(dirname "$root")"
if [[ -d "$root" && ( -d "$root/debootstrap" || ! -x "$root/usr/bin/apt-get" ) ]]; then
    say "removing an unfinished debootstrap at $root"
    rm -rf --one-file-system "$root"
fi
if [[ ! -d "$root" ]]; then
    say "debootstrap $suite into $root (about 2 minutes)"
    t0=$SECONDS
    debootstrap --variant=minbase "$suite" "$root.tmp" ${mirror:+"$mirror"} >"$root.debootstrap.log" 2>&1 \
        || { tail -n 20 "$root.debootstrap.log" >&2; rm -rf --one-file-system "$root.tmp";
             die "debootstrap $suite from ${mirror:-the default archive of debootstrap} failed (is the Debian archive reachable? SPACETIME_SKETCH_MIRROR names another); log: $root.debootstrap.log"; }
    mv "$root.tmp" "$root"
    say "debootstrap done in $((SECONDS - t0)) s"
fi
cp /etc/resolv.conf "$root/etc/resolv.conf" 2>/dev/null || true
say "installing ${#packages[@]} packages (blender and the build toolchain; a few minutes the first time)"
t0=$SECONDS
in_root apt-get "${apt_opts[@]}" -qq update >&2 \
    || die "apt-get update in the $suite root failed (is the Debian archive reachable?)"
in_root env DEBIAN_FRONTEND=noninteractive apt-get "${apt_opts[@]}" -qq install -y \
    --no-install-recommends "${packages[@]}" >"$root.apt.log" 2>&1 \
    || { tail -n 20 "$root.apt.log" >&2; die "installing packages in the $suite root failed; log: $root.apt.log"; }
in_root apt-get clean
say "packages installed in $((SECONDS - t0)) s"
version=$(cd / && in_root sh -c 'cd /tmp && blender -b --factory-startup --python-exit-code 1 --python-expr "import bpy; print(\"STS_BLENDER\", bpy.app.version_string)" 2>/dev/null' | sed -n 's/^STS_BLENDER //p')
[[ -n "$version" ]] || die "Blender in the $suite root does not start"
say "Blender $version ready in $root"
{ [[ -f "$marker" ]] && cat "$marker"; echo; printf '%s\n' "$want"; } | sed '/^$/d' | sort -u >"$marker.tmp"
mv "$marker.tmp" "$marker"
