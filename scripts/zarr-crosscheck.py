#!/usr/bin/env python3
"""OME-Zarr stores through zarr-python, the reference implementation, for voxview's tests.

  zarr-crosscheck.py dump STORE OUTDIR
      Read every level of STORE's multiscale image (and its chunk_ranges arrays, when present)
      with zarr-python; write OUTDIR/levels.json (path, shape, dtype, scale, translation, axes,
      version) and each level's voxels as OUTDIR/<path>.raw (C order, little endian).

  zarr-crosscheck.py write STORE RAW --shape Z,Y,X --dtype u2 --format 2|3 [options]
      Write RAW (C order, little endian, z slowest) as an OME-Zarr store with zarr-python's own
      codecs: --format 2 is NGFF 0.4 (Zarr v2, Blosc lz4 with shuffle), --format 3 is NGFF 0.5
      (Zarr v3, zstd; --shard packs 2x2x2 chunks into one shard). --channels C repeats the volume
      as C channels (channel k = voxels + k) behind t and c axes (5D). --levels N adds N-1
      2x2x2-decimated levels (every other voxel, so each is exact to check).

The installed zarr-python lives in data/python (scripts/test.sh installs it); run with
PYTHONPATH=data/python.
"""
import argparse
import json
import os
import sys

import numpy as np
import zarr


def multiscale_attrs(group):
    attrs = dict(group.attrs)
    if "ome" in attrs:
        return attrs["ome"]["version"], attrs["ome"]["multiscales"][0]
    ms = attrs["multiscales"][0]
    return ms.get("version", "0.4"), ms


def dump(store, outdir):
    os.makedirs(outdir, exist_ok=True)
    group = zarr.open_group(store, mode="r")
    version, ms = multiscale_attrs(group)
    levels = []
    for ds in ms["datasets"]:
        arr = group[ds["path"]]
        data = np.asarray(arr[...])
        data.astype(data.dtype.newbyteorder("<")).tofile(os.path.join(outdir, ds["path"] + ".raw"))
        scale = next(t["scale"] for t in ds["coordinateTransformations"] if t["type"] == "scale")
        translation = next(
            (t["translation"] for t in ds["coordinateTransformations"] if t["type"] == "translation"),
            [0.0] * len(scale),
        )
        entry = {
            "path": ds["path"],
            "shape": list(data.shape),
            "dtype": data.dtype.str.lstrip("<>|="),
            "scale": scale,
            "translation": translation,
            "chunks": list(arr.chunks),
        }
        if "chunk_ranges" in group and ds["path"] in group["chunk_ranges"]:
            ranges = np.asarray(group["chunk_ranges"][ds["path"]][...])
            ranges.astype(ranges.dtype.newbyteorder("<")).tofile(
                os.path.join(outdir, "ranges-" + ds["path"] + ".raw")
            )
            entry["ranges_shape"] = list(ranges.shape)
        levels.append(entry)
    out = {"version": version, "axes": ms["axes"], "levels": levels}
    with open(os.path.join(outdir, "levels.json"), "w") as f:
        json.dump(out, f, indent=1)


def write(args):
    shape = tuple(int(s) for s in args.shape.split(","))
    voxels = np.fromfile(args.raw, dtype=np.dtype(args.dtype).newbyteorder("<")).reshape(shape)
    scale = [float(s) for s in args.scale.split(",")]
    translation = [float(s) for s in args.translation.split(",")]
    chunks = tuple(min(args.chunk, n) for n in shape)
    five_d = args.channels > 0
    if five_d:
        voxels = np.stack([voxels + k for k in range(args.channels)])[np.newaxis]
        chunks = (1, 1) + chunks
    axes = [{"name": n, "type": "space", "unit": args.unit} for n in "zyx"]
    if five_d:
        axes = [{"name": "t", "type": "time"}, {"name": "c", "type": "channel"}] + axes
    lead = [1.0, 1.0] if five_d else []
    lead_t = [0.0, 0.0] if five_d else []
    group = zarr.open_group(args.store, mode="w", zarr_format=args.format)
    datasets = []
    level = voxels
    for i in range(args.levels):
        factor = 2**i
        if i > 0:
            level = level[..., ::2, ::2, ::2]
        path = str(i)
        if args.format == 2:
            from numcodecs import Blosc

            arr = group.create_array(
                path,
                shape=level.shape,
                chunks=chunks,
                dtype=level.dtype,
                compressors=Blosc(cname="lz4", clevel=5, shuffle=Blosc.SHUFFLE),
                fill_value=0,
                chunk_key_encoding={"name": "v2", "separator": "/"},
            )
        else:
            arr = group.create_array(
                path,
                shape=level.shape,
                chunks=chunks,
                shards=tuple(2 * c if j >= len(chunks) - 3 else c for j, c in enumerate(chunks))
                if args.shard
                else None,
                dtype=level.dtype,
                compressors=zarr.codecs.ZstdCodec(level=3),
                fill_value=0,
                dimension_names=[a["name"] for a in axes],
            )
        arr[...] = level
        datasets.append(
            {
                "path": path,
                "coordinateTransformations": [
                    {"type": "scale", "scale": lead + [s * factor for s in scale]},
                    {"type": "translation", "translation": lead_t + translation},
                ],
            }
        )
    ms = {"name": "crosscheck", "axes": axes, "datasets": datasets}
    if args.format == 2:
        ms["version"] = "0.4"
        group.attrs["multiscales"] = [ms]
    else:
        group.attrs["ome"] = {"version": "0.5", "multiscales": [ms]}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump")
    d.add_argument("store")
    d.add_argument("outdir")
    w = sub.add_parser("write")
    w.add_argument("store")
    w.add_argument("raw")
    w.add_argument("--shape", required=True)
    w.add_argument("--dtype", required=True)
    w.add_argument("--format", type=int, choices=[2, 3], required=True)
    w.add_argument("--scale", default="1,1,1")
    w.add_argument("--translation", default="0,0,0")
    w.add_argument("--unit", default="micrometer")
    w.add_argument("--chunk", type=int, default=16)
    w.add_argument("--channels", type=int, default=0)
    w.add_argument("--levels", type=int, default=1)
    w.add_argument("--shard", action="store_true")
    a = p.parse_args()
    if a.cmd == "dump":
        dump(a.store, a.outdir)
    else:
        write(a)


if __name__ == "__main__":
    sys.exit(main())
