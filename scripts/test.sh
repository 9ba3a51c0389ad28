#!/usr/bin/env bash
# The test command: installs what the tests need, fetches the real scans, runs the test suite.
#   scripts/test.sh [extra cargo test arguments]
# Needs root (or sudo) for apt-get only when a system package is missing.
set -euo pipefail
root="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$root"
source scripts/lib.sh

# Mesa's software Vulkan driver (lavapipe) for the GPU tests, the window's libraries and Xvfb for
# the test that opens the real window; dcm2niix for the DICOM geometry cross-check.
ensure_packages "${WINDOW_PACKAGES[@]}" xvfb xauth dcm2niix

# The real scans (a no-op when they are present and verified).
scripts/fetch-datasets.sh
scripts/fetch-dicom-testfiles.sh

# zarr-python, the reference Zarr implementation, for the OME-Zarr cross-check (tests/zarr.rs runs
# scripts/zarr-crosscheck.py with it), into data/python; pinned to the versions the tests were
# made with.
if ! PYTHONPATH=data/python python3 -c "import zarr, numcodecs, numpy" 2>/dev/null; then
  python3 -m pip install --quiet --disable-pip-version-check --target data/python \
    "zarr==3.1.3" "numcodecs==0.16.6" "numpy==2.4.6" "donfig==0.8.1.post1" \
    "crc32c==2.9.post0" "typing_extensions==4.16.0" "packaging==26.4" "pyyaml==6.0.5"
fi

cargo test --locked "$@"
