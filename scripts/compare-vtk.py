#!/usr/bin/env python3
"""Render the CT bone preset with a gradient-opacity curve in VTK's GPU ray-cast mapper (the
mapper 3D Slicer uses) and in voxview, with the same camera, transfer function, gradient opacity,
step and background, and compare the images (voxview compare: RMSE, FLIP).

Needs the CT (scripts/fetch-datasets.sh), a release build, and VTK's Python wheel with an
offscreen OpenGL (EGL, Mesa's llvmpipe here):

    python3 -m venv /tmp/vtkenv && /tmp/vtkenv/bin/pip install vtk numpy
    /tmp/vtkenv/bin/python scripts/compare-vtk.py [--out DIR]

Shading is off in both: VTK's lights are not voxview's headlight, so shaded images would differ
for that alone. The curve is given once, in data units per mm; VTK's mapper measures the gradient
its own way, so the script also renders voxview with the curve's gradients rescaled to find the
scale VTK uses (printed with each RMSE).
"""

import argparse
import math
import os
import subprocess
import sys
import tempfile
import tomllib

import numpy as np
import vtk
from vtk.util import numpy_support

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VOXVIEW = os.path.join(ROOT, "target", "release", "voxview")
DIMS = (256, 256, 108)
SPACING = (0.95703119999999997, 0.95703119999999997, 1.5)
SIZE = 256
# The curve: opacity × 0 where the CT is flat, rising to × 1 at 300 HU/mm (bone edges).
CURVE = [(0.0, 0.0), (300.0, 1.0)]


def camera(preset, half):
    """voxview's camera (src/camera.rs `frame`): eye, view direction, up, vertical fov."""
    c = preset["camera"]
    az, el = math.radians(c["azimuth_deg"]), math.radians(c["elevation_deg"])
    out = (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))
    up = (-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el))
    radius = math.sqrt(sum(h * h for h in half))
    dist = c["distance"] * radius
    target = c.get("target", [0.0, 0.0, 0.0])
    eye = tuple(t + o * dist for t, o in zip(target, out))
    return eye, tuple(target), up, c["fov_y_deg"]


def render_vtk(preset, data, curve, path):
    half = [n * s / 2 for n, s in zip(DIMS, SPACING)]
    img = vtk.vtkImageData()
    img.SetDimensions(*DIMS)
    img.SetSpacing(*SPACING)
    # voxview's render space: voxel centres at (i + 1/2) spacing − half.
    img.SetOrigin(*[-h + s / 2 for h, s in zip(half, SPACING)])
    arr = numpy_support.numpy_to_vtk(data.ravel(), deep=True, array_type=vtk.VTK_SHORT)
    img.GetPointData().SetScalars(arr)
    color = vtk.vtkColorTransferFunction()
    opacity = vtk.vtkPiecewiseFunction()
    for p in preset["transfer"]["points"]:
        color.AddRGBPoint(p["value"], *p["color"])
        opacity.AddPoint(p["value"], p["alpha"])
    gradient = vtk.vtkPiecewiseFunction()
    for g, f in curve:
        gradient.AddPoint(g, f)
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(color)
    prop.SetScalarOpacity(opacity)
    prop.SetGradientOpacity(gradient)
    prop.SetScalarOpacityUnitDistance(min(SPACING))
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOff()
    mapper = vtk.vtkGPUVolumeRayCastMapper()
    mapper.SetInputData(img)
    mapper.AutoAdjustSampleDistancesOff()
    mapper.SetSampleDistance(preset["render"]["step"] * min(SPACING))
    mapper.SetUseJittering(0)
    mapper.SetBlendModeToComposite()
    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)
    ren = vtk.vtkRenderer()
    ren.AddVolume(volume)
    ren.SetBackground(0, 0, 0)
    eye, target, up, fov = camera(preset, half)
    cam = ren.GetActiveCamera()
    cam.SetPosition(*eye)
    cam.SetFocalPoint(*target)
    cam.SetViewUp(*up)
    cam.SetViewAngle(fov)
    ren.ResetCameraClippingRange()
    win = vtk.vtkRenderWindow()
    win.SetOffScreenRendering(1)
    win.SetSize(SIZE, SIZE)
    win.AddRenderer(ren)
    win.Render()
    grab = vtk.vtkWindowToImageFilter()
    grab.SetInput(win)
    grab.Update()
    writer = vtk.vtkPNGWriter()
    writer.SetFileName(path)
    # VTK's image rows run bottom to top; PNG's top to bottom: the writer flips them.
    writer.SetInputConnection(grab.GetOutputPort())
    writer.Write()


def render_voxview(preset_path, curve, path):
    spec = ",".join(f"{g}:{f}" for g, f in curve)
    subprocess.run(
        [
            VOXVIEW, "render", "--volume", os.path.join(ROOT, "data", "cranium.nhdr"),
            "--preset", preset_path, "--deterministic", "--size", f"{SIZE}x{SIZE}",
            "--gradient-opacity", spec, "--out", path,
        ],
        check=True,
        capture_output=True,
    )


def compare(a, b):
    out = subprocess.run([VOXVIEW, "compare", a, b], check=True, capture_output=True, text=True)
    return out.stdout.strip().replace("\n", "; ")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=tempfile.mkdtemp(prefix="vtk-compare-"))
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    preset_file = os.path.join(ROOT, "presets", "cranium", "ct-bone.toml")
    text = open(preset_file).read()
    preset = tomllib.loads(text)
    # Unshaded in both (see the module text).
    unshaded = text.replace("[shading]\nenabled = true", "[shading]\nenabled = false")
    assert unshaded != text, "the preset's shading table changed shape"
    preset_path = os.path.join(args.out, "ct-bone-unshaded.toml")
    open(preset_path, "w").write(unshaded)
    raw = os.path.join(ROOT, "data", "cranium_256x256x108_i16.raw")
    data = np.fromfile(raw, dtype="<i2")
    assert data.size == DIMS[0] * DIMS[1] * DIMS[2], "the raw CT has the wrong size"
    print(f"VTK {vtk.vtkVersion.GetVTKVersion()}; images in {args.out}")
    for name, curve in [("none", [(0.0, 1.0)]), ("curve", CURVE)]:
        vtk_png = os.path.join(args.out, f"vtk-{name}.png")
        render_vtk(preset, data, curve, vtk_png)
        for scale in [1.0, 1.0 / np.mean(SPACING), 1.0 / min(SPACING)]:
            scaled = [(g * scale, f) for g, f in curve]
            vox_png = os.path.join(args.out, f"voxview-{name}-{scale:.4f}.png")
            render_voxview(preset_path, scaled, vox_png)
            print(f"{name}, voxview gradients × {scale:.4f}: {compare(vtk_png, vox_png)}")
            if name == "none":
                break
    none_png = os.path.join(args.out, "vtk-none.png")
    curve_png = os.path.join(args.out, "vtk-curve.png")
    print(f"what the curve changes in VTK's image: {compare(none_png, curve_png)}")
    vox_none = os.path.join(args.out, "voxview-none-1.0000.png")
    vox_curve = os.path.join(args.out, "voxview-curve-1.0000.png")
    print(f"what the curve changes in voxview's image: {compare(vox_none, vox_curve)}")


if __name__ == "__main__":
    sys.exit(main())
