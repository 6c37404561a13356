#!/usr/bin/env bash
# Installs what the build needs on a Debian 12 (bookworm) host, from Debian's archive:
# the toolchain, Eigen, pybind11, GoogleTest, pytest and numpy for the host's Python 3.11,
# scikit-build-core (bookworm-backports) for the cp311 wheel, and debootstrap for the Blender roots.
# Idempotent: installs only what is missing.
set -euo pipefail
say() { printf 'host-deps: %s\n' "$*" >&2; }
packages=(g++ cmake make ninja-build git libeigen3-dev pybind11-dev python3-pybind11 python3-dev
          libgtest-dev python3-pytest python3-numpy python3-build python3-wheel debootstrap util-linux)
backports=(python3-scikit-build-core)
missing=()
for p in "${packages[@]}" "${backports[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing+=("$p")
done
if [[ ${#missing[@]} -eq 0 ]]; then
    say "all present"
    exit 0
fi
[[ $(id -u) -eq 0 ]] || { say "error: missing ${missing[*]}; run as root to install them"; exit 1; }
if ! grep -rqs "bookworm-backports" /etc/apt/sources.list /etc/apt/sources.list.d/; then
    say "adding bookworm-backports to apt's sources"
    cat >/etc/apt/sources.list.d/spacetime-sketch-backports.sources <<'SRC'
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm-backports
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SRC
fi
say "installing ${missing[*]}"
apt-get update -qq
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    $(printf '%s\n' "${missing[@]}" | grep -vxF -f <(printf '%s\n' "${backports[@]}")) >/dev/null
backport_missing=$(printf '%s\n' "${missing[@]}" | grep -xF -f <(printf '%s\n' "${backports[@]}") || true)
if [[ -n "$backport_missing" ]]; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends -t bookworm-backports \
        $backport_missing >/dev/null
fi
say "done"
