#!/usr/bin/env bash
# Regenerates the workstation screenshots in docs/images/: the real window under Xvfb on the
# Colin27 MRI (BSD-3; the CT is GPL-2 and its images are not committed), fetched first: one PNG of
# the window and one of each tab; then the 3D view and the TF editor with the 2D transfer function
# preset.
#   scripts/screenshots.sh
set -euo pipefail
root="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$root"
source scripts/lib.sh
ensure_packages "${WINDOW_PACKAGES[@]}" xvfb xauth
scripts/fetch-datasets.sh
cargo build --locked --release
out=docs/images/workstation
mkdir -p "$out"
xvfb-run -a -s "-screen 0 1920x1200x24" target/release/voxview data/ch2.nii.gz \
    --preset presets/ch2/skin-and-brain.toml --window-size 1600x1000 --screenshots "$out"
two_d="$(mktemp -d)"
xvfb-run -a -s "-screen 0 1920x1200x24" target/release/voxview data/ch2.nii.gz \
    --preset presets/ch2/boundaries-2d.toml --window-size 1600x1000 --screenshots "$two_d"
cp "$two_d/3d-view.png" "$out/3d-view-2d.png"
cp "$two_d/transfer-function.png" "$out/transfer-function-2d.png"
rm -rf "$two_d"
