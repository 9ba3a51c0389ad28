#!/usr/bin/env bash
# Fetch pydicom's own DICOM test files (MIT licence) from the pydicom wheel on PyPI.
#
# Usage: scripts/fetch-dicom-testfiles.sh [DEST_DIR]     (default: <repo root>/data)
#
# Produces DEST_DIR/pydicom/: the wheel's pydicom/data/test_files/ tree (CT_small.dcm, MR_small
# in several transfer syntaxes, RT dose multi-frame objects, a truncated file, the dicomdirtests
# DICOMDIR tree, ...). The wheel is checked against a pinned sha256; DEST_DIR/pydicom/.wheel-sha256
# records what was unpacked, so a second run does nothing. Needs python3 with pip (only when
# something must be fetched).
set -euo pipefail

script_dir="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")" && pwd -P)"
repo_root="$(cd -- "$script_dir/.." && pwd -P)"
dest="${1:-$repo_root/data}"
VERSION="3.0.2"
SHA256="abf971a5440f84dbaf42c4b6758e30e62480902584f8b270b9a5d146e278a07b"
out="$dest/pydicom"

die() { echo "error: $*" >&2; exit 1; }

if [ -f "$out/.wheel-sha256" ] && [ "$(cat -- "$out/.wheel-sha256")" = "$SHA256" ] &&
    [ -f "$out/CT_small.dcm" ]; then
    echo "pydicom $VERSION test files present in $out"
    exit 0
fi
command -v python3 >/dev/null || die "python3 not found (needed to download the pydicom wheel)"
mkdir -p -- "$dest"
work="$(mktemp -d "${TMPDIR:-/tmp}/voxview-pydicom.XXXXXX")"
trap 'rm -rf -- "$work"' EXIT
python3 -m pip download --quiet --no-deps --only-binary=:all: --dest "$work" \
    "pydicom==$VERSION" || die "pip download pydicom==$VERSION failed"
wheel="$work/pydicom-$VERSION-py3-none-any.whl"
[ -f "$wheel" ] || die "pip produced no $wheel"
got="$(sha256sum -- "$wheel" | awk '{print $1}')"
[ "$got" = "$SHA256" ] || die "sha256 mismatch for $(basename -- "$wheel"): expected $SHA256, got $got"
python3 - "$wheel" "$work/x" <<'PY'
import sys, zipfile
with zipfile.ZipFile(sys.argv[1]) as z:
    z.extractall(sys.argv[2], [n for n in z.namelist() if n.startswith("pydicom/data/test_files/")])
PY
[ -f "$work/x/pydicom/data/test_files/CT_small.dcm" ] || die "the wheel holds no test files"
echo "$SHA256" >"$work/x/pydicom/data/test_files/.wheel-sha256"
rm -rf -- "$out.old"
[ -e "$out" ] && mv -- "$out" "$out.old"
mv -- "$work/x/pydicom/data/test_files" "$out"
rm -rf -- "$out.old"
echo "pydicom $VERSION test files unpacked into $out"
