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

cargo test --locked "$@"
