#!/usr/bin/env bash
# Prints the Debian archive this machine's apt uses (the URI serving its own release's main
# component), or nothing when apt names none. No address is
# written in the repository: the machine's own sources decide, and debootstrap's default otherwise.
#
#   debian-mirror.sh            (SPACETIME_SKETCH_MIRROR, when set, wins)
set -euo pipefail
if [[ -n "${SPACETIME_SKETCH_MIRROR:-}" ]]; then
    printf '%s\n' "$SPACETIME_SKETCH_MIRROR"
    exit 0
fi
release=$(. /etc/os-release 2>/dev/null && printf '%s' "${VERSION_CODENAME:-}")
# apt-cache policy lists every index it knows: " 500 ARCHIVE_URI bookworm/main amd64 Packages".
command -v apt-cache >/dev/null || exit 0
apt-cache policy 2>/dev/null | awk -v rel="$release" '
    $2 ~ /^(https?|file):/ && ($3 == rel "/main" || (rel == "" && $3 ~ /\/main$/)) && $2 !~ /security/ {
        print $2; exit }'
