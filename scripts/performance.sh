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
echo "== the workstation's frame time (real window under Xvfb, every tab visible, 3D image 512²)"
source scripts/lib.sh
ensure_packages "${WINDOW_PACKAGES[@]}" xvfb xauth
for preset in ct-bone two-iso-surfaces; do
    xvfb-run -a -s "-screen 0 1920x1200x24" target/release/voxview data/cranium.nhdr \
        --preset "presets/cranium/$preset.toml" --ui-bench 30 --bench-csv "$out/ui-$preset.csv" \
        2>/dev/null | tee "$out/ui-$preset.md"
done
echo "tables in $out; plots copied to docs/images/"
