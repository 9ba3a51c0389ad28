#!/usr/bin/env bash
# The test command: installs what the tests need, fetches the real scans, runs the test suite.
#   scripts/test.sh [extra cargo test arguments]
# Needs root (or sudo) for apt-get only when a system package is missing.
set -euo pipefail
root="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$root"

# System packages: Mesa's software Vulkan driver (lavapipe) for the GPU tests.
packages=(mesa-vulkan-drivers)
missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    echo "installing: ${missing[*]}"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi

# The real scans (a no-op when they are present and verified).
scripts/fetch-datasets.sh

cargo test --locked "$@"
