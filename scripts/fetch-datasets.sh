#!/usr/bin/env bash
# Fetch the real test volumes listed in shared/DATASETS.md from Debian packages.
#
# Usage: scripts/fetch-datasets.sh [DEST_DIR]     (default: <repo root>/data)
#
# Produces in DEST_DIR:
#   brainsmall.den                  libvolpack1-dev         (VolPack density file)
#   cranium_256x256x108_i16.raw     invesalius-examples     (raw i16 LE, CT in HU)
#   cranium.nhdr                    detached NRRD header for the raw CT, spacing
#                                   read from main.plist in the same .inv3 archive
#   ch2.nii.gz                      mricron-data            (Colin27 template)
#   KmeansTest_T1UCharRaw.nii.gz    insighttoolkit5-examples
#
# Each data file is verified against a pinned sha256 and moved into place
# atomically.  If everything is already present and correct, nothing is
# downloaded.  Needs: bash, coreutils (sha256sum, mktemp), tar, gzip, awk;
# and, only when something must be fetched, apt-get and dpkg-deb.
set -euo pipefail

script_dir="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")" && pwd -P)"
repo_root="$(cd -- "$script_dir/.." && pwd -P)"

if [ "$#" -gt 1 ]; then
    echo "usage: $0 [DEST_DIR]" >&2
    exit 2
fi
dest="${1:-$repo_root/data}"

# name | package | path inside the package | sha256 of the extracted file
DATASETS=(
    "brainsmall.den|libvolpack1-dev|./usr/share/doc/libvolpack1-dev/examples/brainsmall.den|eebfa050a1775f556718c2c9716cb624bc2270392e82176b1ce4812b36d4f286"
    "cranium_256x256x108_i16.raw|invesalius-examples|./usr/share/doc/invesalius-examples/examples/Cranium.inv3|d87fd5e6aaf2c4fdf4f3fe28ee3335192fc2464ed8e9682fc78530cb837938da"
    "ch2.nii.gz|mricron-data|./usr/share/mricron/templates/ch2.nii.gz|a009051127f64dc3dd554d5f5b589870ea72106d9642c21b4e7093e478cfc309"
    "KmeansTest_T1UCharRaw.nii.gz|insighttoolkit5-examples|./usr/share/doc/insighttoolkit5-examples/examples/Data/KmeansTest_T1UCharRaw.nii.gz|e0e5975587f3f7916804bdd317c493cdb99cdb3703bf2671d458528f62510327"
)
CT_RAW="cranium_256x256x108_i16.raw"
CT_NHDR="cranium.nhdr"
# Layout of the CT volume: C order (z, y, x) = (108, 256, 256) int16.
CT_SHAPE_ZYX="108 256 256"
CT_SIZES_XYZ="256 256 108"

die() { echo "error: $*" >&2; exit 1; }

sha256_of() { sha256sum -- "$1" | awk '{print $1}'; }

# True when $1 exists and has sha256 $2.
file_ok() { [ -f "$1" ] && [ "$(sha256_of "$1")" = "$2" ]; }

# True when the NRRD header exists and at least points at the raw file with
# the expected layout (its spacing comes from main.plist and is not pinned).
nhdr_ok() {
    [ -f "$1" ] &&
        [ "$(head -n 1 -- "$1")" = "NRRD0004" ] &&
        grep -qx "sizes: $CT_SIZES_XYZ" -- "$1" &&
        grep -qx "data file: $CT_RAW" -- "$1"
}

mkdir -p -- "$dest"
dest="$(cd -- "$dest" && pwd -P)"

# ---- fast path: everything present and correct -> no apt at all -----------
need=()
for entry in "${DATASETS[@]}"; do
    IFS='|' read -r name pkg path sha <<<"$entry"
    if ! file_ok "$dest/$name" "$sha"; then
        need+=("$entry")
    fi
done
need_nhdr=0
nhdr_ok "$dest/$CT_NHDR" || need_nhdr=1

if [ "${#need[@]}" -eq 0 ] && [ "$need_nhdr" -eq 0 ]; then
    echo "all datasets present and verified in $dest"
    exit 0
fi

command -v apt-get >/dev/null || die "apt-get not found (needed to download Debian packages)"
command -v dpkg-deb >/dev/null || die "dpkg-deb not found"

# ---- temporary state, removed on any exit ---------------------------------
work="$(mktemp -d "${TMPDIR:-/tmp}/voxview-fetch.XXXXXX")"
partials=()
cleanup() {
    local f
    for f in "${partials[@]+"${partials[@]}"}"; do
        rm -f -- "$f"
    done
    rm -rf -- "$work"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM
# As root, apt drops privileges to _apt for downloads; let it write here so it
# does not fall back to an unsandboxed download with a warning.
mkdir -p -- "$work/deb"
if [ "$(id -u)" -eq 0 ] && id _apt >/dev/null 2>&1; then
    chmod 0711 -- "$work"
    chown _apt -- "$work/deb" 2>/dev/null || true
fi

updated=0
# Download package $1 into $work/deb (at most once); set DEB to its path.
# (Sets globals rather than printing, so it must not run in a subshell.)
fetch_deb() {
    local pkg="$1" log="$work/apt-$1.log" deb
    deb="$(find "$work/deb" -maxdepth 1 -name "${pkg}_*.deb" -print -quit)"
    if [ -z "$deb" ]; then
        if ! (cd "$work/deb" && apt-get -q download "$pkg") >"$log" 2>&1; then
            if [ "$updated" -eq 0 ]; then
                updated=1
                apt-get -q update >"$work/apt-update.log" 2>&1 ||
                    { cat "$work/apt-update.log" >&2; die "apt-get update failed"; }
            fi
            if ! (cd "$work/deb" && apt-get -q download "$pkg") >"$log" 2>&1; then
                cat "$log" >&2
                die "apt-get download $pkg failed"
            fi
        fi
        deb="$(find "$work/deb" -maxdepth 1 -name "${pkg}_*.deb" -print -quit)"
        [ -n "$deb" ] || die "apt-get download $pkg produced no .deb"
    fi
    DEB="$deb"
}

# New temporary file in the destination directory (same filesystem as the
# target, so the final mv is an atomic rename); registered for cleanup and
# returned in PART (not printed: must not run in a subshell).
new_partial() {
    PART="$(mktemp "$dest/.$1.XXXXXX.part")"
    partials+=("$PART")
}

# Check $1 against sha256 $2 and rename it to $dest/$3, or fail loudly.
install_checked() {
    local tmp="$1" want="$2" name="$3" got
    got="$(sha256_of "$tmp")"
    if [ "$got" != "$want" ]; then
        rm -f -- "$tmp"
        die "sha256 mismatch for $name: expected $want, got $got"
    fi
    chmod 0644 -- "$tmp"
    mv -f -- "$tmp" "$dest/$name"
}

# Values of the <real>/<integer> array that follows <key>$1</key> in a plist.
plist_array() {
    awk -v key="<key>$1</key>" '
        index($0, key) { inarr = 1; next }
        inarr && /<\/array>/ { exit }
        inarr && match($0, /<(real|integer)>[^<]*<\/(real|integer)>/) {
            v = substr($0, RSTART, RLENGTH)
            sub(/^<(real|integer)>/, "", v); sub(/<\/(real|integer)>$/, "", v)
            out = out (out == "" ? "" : " ") v
        }
        END { print out }
    ' "$2"
}
# Value of the <string> that follows <key>$1</key> (first occurrence).
plist_string() {
    awk -v key="<key>$1</key>" '
        index($0, key) { want = 1; next }
        want && match($0, /<string>[^<]*<\/string>/) {
            v = substr($0, RSTART + 8, RLENGTH - 17); print v; exit
        }
    ' "$2"
}

# Write cranium.nhdr from the main.plist at $1.
write_nhdr() {
    local plist="$1" shape dtype spacing s n=0 tmp
    shape="$(plist_array shape "$plist")"
    dtype="$(plist_string dtype "$plist")"
    spacing="$(plist_array spacing "$plist")"
    [ "$shape" = "$CT_SHAPE_ZYX" ] ||
        die "main.plist: matrix shape is '$shape', expected '$CT_SHAPE_ZYX'"
    [ "$dtype" = "int16" ] || die "main.plist: matrix dtype is '$dtype', expected 'int16'"
    for s in $spacing; do
        [[ "$s" =~ ^[0-9]*\.?[0-9]+([eE][-+]?[0-9]+)?$ ]] ||
            die "main.plist: spacing value '$s' is not a positive number"
        n=$((n + 1))
    done
    [ "$n" -eq 3 ] || die "main.plist: expected 3 spacing values, got '$spacing'"
    # plist spacing is (x, y, z), matching NRRD axis order (x fastest).
    new_partial "$CT_NHDR"
    tmp="$PART"
    {
        echo "NRRD0004"
        echo "type: short"
        echo "dimension: 3"
        echo "sizes: $CT_SIZES_XYZ"
        echo "spacings: $spacing"
        echo "endian: little"
        echo "encoding: raw"
        echo "data file: $CT_RAW"
    } >"$tmp"
    chmod 0644 -- "$tmp"
    mv -f -- "$tmp" "$dest/$CT_NHDR"
    echo "$CT_NHDR: written (spacings $spacing from main.plist)"
}

ct_done=0
for entry in "${need[@]+"${need[@]}"}"; do
    IFS='|' read -r name pkg path sha <<<"$entry"
    if [ -e "$dest/$name" ]; then
        echo "$name: present but sha256 differs; fetching from $pkg"
    else
        echo "$name: fetching from $pkg"
    fi
    fetch_deb "$pkg"
    deb="$DEB"
    new_partial "$name"
    tmp="$PART"
    if [ "$name" = "$CT_RAW" ]; then
        # The package holds an InVesalius project (.inv3 = tar.gz); the volume
        # is its member */matrix.dat, the metadata */main.plist.
        inv3="$work/Cranium.inv3"
        dpkg-deb --fsys-tarfile "$deb" | tar -xOf - -- "$path" >"$inv3" ||
            die "could not extract $path from $deb"
        tar -xzO --wildcards -f "$inv3" -- '*/matrix.dat' >"$tmp" ||
            die "could not extract */matrix.dat from Cranium.inv3"
        install_checked "$tmp" "$sha" "$name"
        echo "$name: ok (sha256 verified)"
        tar -xzO --wildcards -f "$inv3" -- '*/main.plist' >"$work/main.plist" ||
            die "could not extract */main.plist from Cranium.inv3"
        write_nhdr "$work/main.plist"
        ct_done=1
    else
        dpkg-deb --fsys-tarfile "$deb" | tar -xOf - -- "$path" >"$tmp" ||
            die "could not extract $path from $deb"
        install_checked "$tmp" "$sha" "$name"
        echo "$name: ok (sha256 verified)"
    fi
done

# Raw CT was fine but its header is missing or malformed: rebuild the header.
if [ "$need_nhdr" -eq 1 ] && [ "$ct_done" -eq 0 ]; then
    echo "$CT_NHDR: missing or malformed; reading main.plist from invesalius-examples"
    fetch_deb invesalius-examples
    dpkg-deb --fsys-tarfile "$DEB" |
        tar -xOf - -- ./usr/share/doc/invesalius-examples/examples/Cranium.inv3 |
        tar -xzOf - --wildcards -- '*/main.plist' >"$work/main.plist" ||
        die "could not extract main.plist from invesalius-examples"
    write_nhdr "$work/main.plist"
fi

echo "all datasets present and verified in $dest"
