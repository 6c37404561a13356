#!/usr/bin/env bash
# The README's two commands on a clean Debian 12 machine: a bookworm root made with debootstrap
# (minbase) holding only g++, cmake and python3, as a fresh machine like ours has them, where
# `cmake --workflow --preset demo` then `cmake --workflow --preset test` run as root in a copy of
# the checkout at /root/spacetime-sketch, with nothing installed first (the configure step
# installs what it needs, tests/tools/host_deps.cmake).
#
#   clean-machine.sh [--keep] [SOURCE_DIR]      (as root; SOURCE_DIR: this script's checkout)
#
# The root is provisioned once into the cache next to the Blender roots
# ($SPACETIME_SKETCH_CACHE, else $XDG_CACHE_HOME/spacetime-sketch, else ~/.cache/spacetime-sketch;
# roots/bookworm-clean, marker file) and reused as it is afterwards. It stays pristine: each run
# works on a throwaway copy-on-write view of it (overlayfs in a private mount namespace, upper dir
# in a temp dir; a plain copy when overlayfs is not available), removed afterwards (--keep leaves
# it for a look). The checkout's tracked files go in as they are in the working tree (uncommitted
# edits included); the cache is bind-mounted inside, so the provisioned Blender roots are reused.
# The whole run's output is also kept in roots/bookworm-clean.run.log.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
say() { printf 'clean-machine: %s\n' "$*" >&2; }
die() { printf 'clean-machine: error: %s\n' "$*" >&2; exit 1; }

keep=false
src=
for arg in "$@"; do
    case $arg in
        --keep) keep=true ;;
        -*) die "unknown option $arg (use --keep)" ;;
        *) src=$arg ;;
    esac
done
[[ -z ${STS_CLEAN_MACHINE:-} ]] || die "already inside the clean machine: not running it again in itself"
[[ $(id -u) -eq 0 ]] || die "the clean-machine test needs root (debootstrap, mounts, chroot)"
src=$(cd "${src:-$here/../..}" 2>/dev/null && pwd) || die "no checkout at ${src:-$here/../..}"
[[ -f "$src/CMakePresets.json" ]] || die "$src is not a Space-Time Sketch checkout (no CMakePresets.json)"
for tool in unshare mount chroot git tar flock; do
    command -v "$tool" >/dev/null || die "$tool is not installed"
done

if [[ -n ${SPACETIME_SKETCH_CACHE:-} ]]; then
    cache=$SPACETIME_SKETCH_CACHE
elif [[ -n ${XDG_CACHE_HOME:-} ]]; then
    cache=$XDG_CACHE_HOME/spacetime-sketch
else
    cache=$HOME/.cache/spacetime-sketch
fi
mkdir -p "$cache/roots"
cache=$(cd "$cache" && pwd -P)
[[ "$cache/" != "$(cd "$src" && pwd -P)/"* ]] || die "the cache ($cache) must lie outside the checkout"
root=$cache/roots/bookworm-clean
log=$root.run.log

# --- The clean root, provisioned once ---------------------------------------------------------------
# A fresh Debian 12 machine like ours, for this purpose: its compiler, CMake and Python (no
# recommends). apt, chroot, mount and unshare come with minbase (Essential and required packages).
packages=(g++ cmake python3)
marker="$root/.spacetime-sketch-provisioned"
want="$(printf '%s\n' "${packages[@]}")"
apt_opts=(-o Acquire::Check-Valid-Until=false -o Acquire::Retries=3 -o Dpkg::Use-Pty=0)
in_root() {  # a command in the root itself (provisioning only), in a private mount namespace
    unshare --mount --propagation private -- bash -c '
        root=$1; shift
        mount -t proc proc "$root/proc"
        mount --rbind /dev "$root/dev"
        exec chroot "$root" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root LANG=C.UTF-8 "$@"' _ "$root" "$@"
}
provision() {
    command -v debootstrap >/dev/null || die "debootstrap is not installed (apt-get install debootstrap)"
    local mirror t0
    mirror=$("$here/debian-mirror.sh" || true)
    if [[ -d "$root" && ( -d "$root/debootstrap" || ! -x "$root/usr/bin/apt-get" ) ]]; then
        say "removing an unfinished debootstrap at $root"
        rm -rf --one-file-system "$root"
    fi
    if [[ ! -d "$root" ]]; then
        say "debootstrap bookworm (minbase) into $root (a minute or two)"
        t0=$SECONDS
        rm -rf --one-file-system "$root.tmp"
        debootstrap --variant=minbase bookworm "$root.tmp" ${mirror:+"$mirror"} >"$root.debootstrap.log" 2>&1 \
            || { tail -n 20 "$root.debootstrap.log" >&2; rm -rf --one-file-system "$root.tmp";
                 die "debootstrap bookworm from ${mirror:-the default archive of debootstrap} failed (is the Debian archive reachable? SPACETIME_SKETCH_MIRROR names another); log: $root.debootstrap.log"; }
        mv "$root.tmp" "$root"
        say "debootstrap done in $((SECONDS - t0)) s"
    fi
    cp -L /etc/resolv.conf "$root/etc/resolv.conf" 2>/dev/null || true
    say "installing ${packages[*]} (nothing else: no recommends)"
    t0=$SECONDS
    in_root apt-get "${apt_opts[@]}" -qq update >&2 || die "apt-get update in the clean root failed (is the Debian archive reachable?)"
    in_root env DEBIAN_FRONTEND=noninteractive apt-get "${apt_opts[@]}" -qq install -y --no-install-recommends \
        "${packages[@]}" >"$root.apt.log" 2>&1 \
        || { tail -n 20 "$root.apt.log" >&2; die "installing ${packages[*]} in the clean root failed; log: $root.apt.log"; }
    in_root apt-get clean  # the package lists stay, as on a machine in use
    local tool
    for tool in unshare mount chroot apt-get g++ cmake python3; do
        in_root sh -c "command -v $tool" >/dev/null || die "the clean root has no $tool"
    done
    say "packages installed in $((SECONDS - t0)) s: $(in_root sh -c 'g++ --version | head -n1; cmake --version | head -n1; python3 --version' | tr '\n' ';' | sed 's/;$//; s/;/, /g')"
    printf '%s' "$want" >"$marker"
}
exec 9>"$root.lock"
flock 9  # one provisioning at a time; runs on views may overlap
if [[ -f "$marker" && "$(cat "$marker")" == "$want" ]]; then
    say "reusing the clean bookworm root $root"
else
    provision
fi
flock -u 9

# --- One run, on a throwaway view --------------------------------------------------------------------
tmp=$(mktemp -d "${TMPDIR:-/var/tmp}/sts-clean-machine.XXXXXX")
cleanup() {
    if $keep; then
        say "kept the run's files in $tmp (overlay upper dir: $tmp/upper)"
    else
        rm -rf --one-file-system "$tmp"
    fi
}
trap cleanup EXIT
mkdir -p "$tmp/upper" "$tmp/work" "$tmp/view"

# The checkout's tracked files as they are in the working tree (deleted ones left out).
git -c safe.directory="$src" -C "$src" ls-files -z >"$tmp/tracked" || die "git ls-files in $src failed"
files=()
while IFS= read -r -d '' f; do
    if [[ -e "$src/$f" || -L "$src/$f" ]]; then files+=("$f"); fi
done <"$tmp/tracked"
[[ ${#files[@]} -gt 0 ]] || die "git ls-files lists no files in $src"
printf '%s\0' "${files[@]}" | tar -C "$src" --null -T - --owner=0 --group=0 -cf "$tmp/checkout.tar" \
    || die "could not copy the checkout's tracked files"
say "copying ${#files[@]} tracked files of $src (working tree) to /root/spacetime-sketch in the clean machine"

inside_cache=/var/cache/spacetime-sketch  # SPACETIME_SKETCH_CACHE inside: the host's $cache
# Exactly the README's two commands, as root, in the checkout; each one's exit code and time.
inner='cd /root/spacetime-sketch || exit 1
for preset in demo test; do
    t0=$SECONDS
    printf "clean-machine: # cmake --workflow --preset %s\n" "$preset"
    cmake --workflow --preset "$preset"
    rc=$?
    printf "STS-CLEAN %s %d %d\n" "$preset" "$rc" "$((SECONDS - t0))"
    [ "$rc" -eq 0 ] || exit "$rc"
    if [ "$preset" = demo ] && ! { [ -s build/demo/demo.blend ] && [ -s build/demo/demo.png ]; }; then
        echo "STS-CLEAN demo-output 1 0"; exit 1
    fi
done'

say "running the README's two commands in a clean Debian 12 root (a view of $root), with the Blender roots of $cache; log: $log"
set +e
unshare --mount --propagation private -- bash -c '
    set -e
    root=$1 tmp=$2 cache=$3 inside_cache=$4 inner=$5
    view=$tmp/view
    if mount -t overlay overlay -o "lowerdir=$root,upperdir=$tmp/upper,workdir=$tmp/work" "$view" 2>/dev/null; then
        echo "clean-machine: a copy-on-write view of $root (overlayfs, upper dir $tmp/upper)"
    else
        echo "clean-machine: overlayfs not available: a copy of $root in $view (cp -a)"
        cp -a "$root/." "$view/"
    fi
    rm -f "$view/.spacetime-sketch-provisioned"
    mount -t proc proc "$view/proc"
    mount --rbind /dev "$view/dev"
    mount --rbind /sys "$view/sys"
    mkdir -p "$view/tmp"; chmod 1777 "$view/tmp"
    rm -f "$view/etc/resolv.conf"; cp -L /etc/resolv.conf "$view/etc/resolv.conf"
    mkdir -p "$view$inside_cache"; mount --bind "$cache" "$view$inside_cache"
    mkdir -p "$view/root/spacetime-sketch"; tar -C "$view/root/spacetime-sketch" -xf "$tmp/checkout.tar"
    exec chroot "$view" /usr/bin/env -i HOME=/root USER=root LOGNAME=root SHELL=/bin/bash LANG=C.UTF-8 \
        TERM="${TERM:-dumb}" PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
        SPACETIME_SKETCH_CACHE="$inside_cache" STS_CLEAN_MACHINE=1 /bin/bash -c "$inner"' \
    _ "$root" "$tmp" "$cache" "$inside_cache" "$inner" </dev/null 2>&1 | tee "$log"
rc=${PIPESTATUS[0]}
set -e

# Nothing stays mounted: every mount lived in the private namespace.
if grep -qF "$tmp" /proc/self/mountinfo; then
    die "something is still mounted under $tmp: $(grep -F "$tmp" /proc/self/mountinfo | awk '{print $5}' | tr '\n' ' ')"
fi
timings=$(awk '$1 == "STS-CLEAN" && $3 == 0 { printf "%s%s %d s", sep, $2, $4; sep = ", " }' "$log")
if [[ $rc -ne 0 ]]; then
    failed=$(awk '$1 == "STS-CLEAN" && $3 != 0 { print $2 " " $3; exit }' "$log")
    printf '\nclean-machine: the last lines of %s:\n' "$log" >&2
    grep -v '^STS-CLEAN ' "$log" | tail -n 40 >&2
    case $failed in
        demo-output*) die "\`cmake --workflow --preset demo\` passed but left no build/demo/demo.blend and demo.png${timings:+ ($timings)}" ;;
        "") die "the clean machine could not run the commands (exit $rc); log: $log" ;;
        *) die "\`cmake --workflow --preset ${failed% *}\` failed in the clean machine (exit ${failed#* })${timings:+; passed: $timings}; log: $log" ;;
    esac
fi
say "passed on a clean Debian 12 machine: $timings (Blender roots cached)"
