#!/usr/bin/env bash
# A large multi-resolution test volume for the OME-Zarr benchmarks, written chunk by chunk (never
# whole in memory): the `octaves` phantom (structure at every scale inside a ball, empty corners)
# as u16, with its pyramid and per-chunk ranges.
#   scripts/make-scale-volume.sh [SIZE] [OUT]
#   SIZE  NXxNYxNZ (default 4096x4096x1024: 16 Gi voxels, 32 GiB as u16, about 11 GiB on disk)
#   OUT   the store (default data/scale/octaves-SIZE.zarr; left alone when it exists)
set -euo pipefail
root="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$root"
size="${1:-4096x4096x1024}"
out="${2:-data/scale/octaves-$size.zarr}"
if [[ -e "$out" ]]; then
  echo "$out exists; nothing to do"
  exit 0
fi
mkdir -p "$(dirname -- "$out")"
cargo build --release --locked --quiet
target/release/voxview convert "phantom:octaves:$size:u16" "$out" --chunk 64
# The levels, and the finest that fits 256 MiB read back.
target/release/voxview info "$out" --max-mib 256
