#!/usr/bin/env python3
"""Write the small NIfTI / Analyze files under tests/data/nifti with nibabel, an independent
writer, so the reader is checked against files it did not make.

    python3 -m venv /tmp/nib && /tmp/nib/bin/pip install nibabel numpy
    /tmp/nib/bin/python scripts/make-nifti-fixtures.py tests/data/nifti

Every file holds the same 7x5x4 int16 volume, value(i, j, k) = i + 10 j + 100 k (+ 1000 t in the
4D files), with an oblique affine (n2-big.nii: big-endian float32); expected.json records the affine nibabel reports (RAS mm)."""
import json
import os
import sys

import nibabel as nib
import numpy as np

out = sys.argv[1]
os.makedirs(out, exist_ok=True)
i, j, k = np.meshgrid(np.arange(7), np.arange(5), np.arange(4), indexing="ij")
vol = (i + 10 * j + 100 * k).astype(np.int16)
vol4 = np.stack([vol + 1000 * t for t in range(3)], axis=-1).astype(np.int16)

c, s = np.cos(0.3), np.sin(0.3)
affine = np.array(
    [
        [0.9 * c, -1.1 * s, 0.0, -12.5],
        [0.9 * s, 1.1 * c, 0.0, 30.25],
        [0.0, 0.0, 2.5, -7.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
)


def save(img, name, sform=True):
    if sform:
        img.set_sform(affine, code=1)
        img.set_qform(affine, code=1)
    nib.save(img, os.path.join(out, name))


save(nib.Nifti1Image(vol, affine), "n1.nii")
save(nib.Nifti2Image(vol, affine), "n2.nii")
save(nib.Nifti2Image(vol, affine, header=nib.Nifti2Header(endianness=">")), "n2-big.nii")
save(nib.Nifti1Pair(vol, affine), "pair1.hdr")
save(nib.Nifti2Pair(vol, affine), "pair2.hdr")
save(nib.Nifti1Pair(vol, affine), "pairgz.img.gz")
save(nib.Nifti1Image(vol4, affine), "n1-4d.nii")
save(nib.Nifti2Image(vol4, affine), "n2-4d.nii")
five = nib.Nifti1Image(vol4[..., np.newaxis, :2], affine)
save(five, "n1-5d.nii")
analyze = nib.AnalyzeImage(vol, np.diag([0.9, 1.1, 2.5, 1.0]))
nib.save(analyze, os.path.join(out, "analyze.hdr"))

expected = {}
for name in sorted(os.listdir(out)):
    if name.endswith((".nii", ".hdr", ".img.gz")):
        img = nib.load(os.path.join(out, name))
        h = img.header
        expected[name] = {
            "class": type(img).__name__,
            "shape": list(img.shape),
            "affine": img.affine.tolist(),
            "byteorder": h.endianness,
            "dtype": str(h.get_data_dtype()),
        }
with open(os.path.join(out, "expected.json"), "w") as f:
    json.dump(expected, f, indent=1, sort_keys=True)
    f.write("\n")
