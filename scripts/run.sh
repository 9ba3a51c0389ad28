#!/usr/bin/env bash
# Runs the workstation: installs what the window needs when it is missing, builds in release
# mode and opens voxview on the given volume (the built-in Shepp-Logan phantom when none).
#   scripts/run.sh [VOLUME] [voxview options]
# Without a display ($DISPLAY and $WAYLAND_DISPLAY unset) it opens the window in a virtual X
# server (Xvfb) and writes screenshots of every tab to screenshots/ instead.
set -euo pipefail
root="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$root"
source scripts/lib.sh

if [ -n "${DISPLAY:-}" ] || [ -n "${WAYLAND_DISPLAY:-}" ]; then
    ensure_packages "${WINDOW_PACKAGES[@]}"
    exec cargo run --locked --release -- "$@"
fi
ensure_packages "${WINDOW_PACKAGES[@]}" xvfb xauth
echo "no display: running under Xvfb and writing screenshots of every tab to screenshots/"
cargo build --locked --release
xvfb-run -a -s "-screen 0 1920x1200x24" target/release/voxview "$@" --screenshots screenshots
