#!/usr/bin/env bash
# Installs the Debian packages the build and tests need, only those missing, by name.
# Usage: install-debs.sh tools/debian-packages.txt  (lines `package version-tested`, # comments)
# As root it uses apt-get; otherwise it stops and prints the exact command. Afterwards it prints
# one notice per package whose installed version is not the tested one (a notice, not an error).
set -euo pipefail
list=${1:-tools/debian-packages.txt}
pkgs=()
declare -A tested=()
while read -r pkg version _; do
    [[ -z ${pkg:-} || $pkg == \#* ]] && continue
    pkgs+=("$pkg")
    tested[$pkg]=${version:-}
done <"$list"

installed_version() {
    dpkg-query -W -f='${Status} ${Version}' "$1" 2>/dev/null \
        | sed -n 's/^install ok installed //p'
}

missing=()
for pkg in "${pkgs[@]}"; do
    [ -n "$(installed_version "$pkg")" ] || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
    if [ "$(id -u)" -ne 0 ]; then
        echo "uavarm needs these Debian packages: ${missing[*]}" >&2
        echo "Install them with:  sudo apt-get update && sudo apt-get install -y ${missing[*]}" >&2
        exit 1
    fi
    echo "Installing Debian packages: ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
fi
for pkg in "${pkgs[@]}"; do
    have=$(installed_version "$pkg")
    want=${tested[$pkg]}
    if [ -n "$want" ] && [ "$have" != "$want" ]; then
        echo "note: Debian package $pkg is $have here; uavarm was tested with $want ($list)"
    fi
done
