#!/usr/bin/env bash
# Run a command inside a provisioned Debian root, in a private mount namespace so that nothing
# stays mounted afterwards and parallel runs do not collide.
#
#   in-root.sh ROOT_DIR [--bind DIR]... [--cwd DIR] -- COMMAND [ARG]...
#
# Each --bind DIR (a host directory) appears at the same path inside the root, so paths are the
# same inside and out. The working directory defaults to /tmp inside the root (Blender needs one
# that exists there).
set -euo pipefail
root=${1:?usage: in-root.sh ROOT_DIR [--bind DIR]... [--cwd DIR] -- COMMAND...}
shift
binds=()
cwd=/tmp
while [[ $# -gt 0 ]]; do
    case $1 in
        --bind) binds+=("$(realpath "$2")"); shift 2 ;;
        --cwd) cwd=$2; shift 2 ;;
        --) shift; break ;;
        *) echo "in-root.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
[[ -x "$root/usr/bin/env" ]] || { echo "in-root.sh: $root is not a provisioned root" >&2; exit 2; }
[[ $(id -u) -eq 0 ]] || { echo "in-root.sh: running inside a Debian root needs root" >&2; exit 2; }
exec unshare --mount --propagation private -- bash -c '
    set -e
    root=$1; cwd=$2; n=$3; shift 3
    mount -t proc proc "$root/proc"
    mount --rbind /dev "$root/dev"
    mkdir -p "$root/tmp"; chmod 1777 "$root/tmp"
    [ -e "$root/etc/mtab" ] || ln -s ../proc/self/mounts "$root/etc/mtab"
    for ((k = 0; k < n; k++)); do
        mkdir -p "$root$1"; mount --bind "$1" "$root$1"; shift
    done
    exec chroot "$root" /usr/bin/env -C "$cwd" HOME=/root LANG=C.UTF-8 \
        PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin "$@"' \
    _ "$root" "$cwd" "${#binds[@]}" "${binds[@]}" "$@"
