#!/usr/bin/env bash
# Regenerate every figure in docs/PERFORMANCE.md: the benchmarks' tables go to OUT/*.md and the
# time-against-error plots to docs/images/. Needs the datasets (scripts/fetch-datasets.sh).
#   scripts/performance.sh [OUT]     (default: target/performance)
set -euo pipefail
root="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$root"
out="${1:-target/performance}"
mkdir -p "$out"
scripts/fetch-datasets.sh
for b in load raycast methods skipping; do
    echo "== cargo bench --bench $b"
    cargo bench --bench "$b" 2>/dev/null | grep -E '^(\||adapter|volume|threads)' | tee "$out/$b.md"
done
echo "== voxview bench"
cargo run --release --quiet -- bench --volume phantom:marschner-lobb:41 --volume data/cranium.nhdr \
    --steps 2,1,0.5,0.25 --size 256x256 --runs 3 --out "$out/time-vs-error" 2>/dev/null
cp "$out"/time-vs-error/*.png docs/images/
echo "== CT bone at 512²: refined segments, the equal-error table and what shading costs, in rounds"
cargo run --release --quiet -- bench --volume data/cranium.nhdr --preset presets/cranium/ct-bone.toml \
    --methods raycast --sample-at start,mid --gradients on-the-fly,precomputed --sampling fixed,refined \
    --shading on,off --steps 1,0.5,0.25 --size 512x512 --runs 5 --out "$out/refined" 2>/dev/null \
    | grep -A40 '^| volume | RMSE'
echo "== the slicing methods' shading cost (CT bone 512²)"
cargo run --release --quiet -- bench --volume data/cranium.nhdr --preset presets/cranium/ct-bone.toml \
    --methods slice-view,slice-object --sample-at mid --gradients precomputed --shading on,off \
    --steps 1,0.5 --size 512x512 --runs 5 --out "$out/slicing-shading" >/dev/null 2>&1
cat "$out/slicing-shading/shading.md"
echo "== refined segments with the 2D transfer function (MRI boundaries preset, 512²)"
cargo run --release --quiet -- bench --volume data/ch2.nii.gz --preset presets/ch2/boundaries-2d.toml \
    --methods raycast --sample-at start,mid --gradients on-the-fly,precomputed --sampling fixed,refined \
    --steps 1,0.5,0.25 --size 512x512 --runs 3 --out "$out/refined-2d" 2>/dev/null \
    | grep -A10 '^| volume | RMSE'
echo "== the workstation's frame time (real window under Xvfb, every tab visible, 3D image 512²)"
source scripts/lib.sh
ensure_packages "${WINDOW_PACKAGES[@]}" xvfb xauth
for preset in ct-bone two-iso-surfaces; do
    xvfb-run -a -s "-screen 0 1920x1200x24" target/release/voxview data/cranium.nhdr \
        --preset "presets/cranium/$preset.toml" --ui-bench 30 --bench-csv "$out/ui-$preset.csv" \
        2>/dev/null | tee "$out/ui-$preset.md"
done
echo "== bricked ray casting (OME-Zarr): the CT bricked and whole, then the 4096×4096×1024 store"
v=target/release/voxview
[ -e "$out/ct.zarr" ] || "$v" convert data/cranium.nhdr "$out/ct.zarr" >/dev/null
[ -e "$out/ct16.zarr" ] || "$v" convert data/cranium.nhdr "$out/ct16.zarr" --chunk 16 >/dev/null
scripts/make-scale-volume.sh >/dev/null
big=data/scale/octaves-4096x4096x1024.zarr
ct=(--preset presets/cranium/ct-bone.toml --deterministic --size 256x256 --repeat 5)
for round in 1 2; do
    "$v" render --volume data/cranium.nhdr "${ct[@]}" --gradients on-the-fly --out "$out/ct-whole.png" 2>&1 | grep -E 'warm'
    "$v" render --volume data/cranium.nhdr "${ct[@]}" --gradients on-the-fly --no-skip --out "$out/ct-noskip.png" 2>&1 | grep -E 'warm'
    "$v" render --volume "$out/ct.zarr" --bricked --lod 0 "${ct[@]}" --out "$out/ct-bricked.png" 2>&1 | grep -E 'warm|first image|high-water'
    "$v" compare "$out/ct-whole.png" "$out/ct-bricked.png"
    for s in "" --no-skip; do
        "$v" render --volume "$out/ct16.zarr" --bricked --lod 0 "${ct[@]}" $s --out "$out/ct16.png" 2>&1 | grep -E 'warm|bricks:'
    done
    "$v" render --volume "$big" --bricked --size 256x256 --deterministic --repeat 3 --out "$out/big.png" 2>&1 | grep -E 'warm|bricks:|step:|first image|high-water'
    "$v" render --volume "$big" --bricked --gpu-budget 700 --size 256x256 --deterministic --repeat 3 --out "$out/big.png" 2>&1 | grep -E 'warm|bricks:|first image|high-water'
    "$v" render --volume "$big" --bricked --gpu-budget 128 --cpu-budget 256 --size 256x256 --deterministic --repeat 3 --out "$out/big-small.png" 2>&1 | grep -E 'warm|bricks:|first image|high-water'
done | tee "$out/bricked.txt"
echo "== the workstation on the 4096×4096×1024 store: the UI benchmark, two runs"
for round in 1 2; do
    xvfb-run -a -s "-screen 0 1600x1000x24" "$v" "$big" --ui-bench 10 --bench-image 256x256 \
        --bench-csv "$out/ui-bricked-$round.csv" 2>&1 | grep -E '^\||refined'
done | tee "$out/ui-bricked.txt"
echo "tables in $out; plots copied to docs/images/"
