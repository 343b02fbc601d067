#!/usr/bin/env python3
"""fathom beside VTK's CPU volume renderer, in one run (ANCHORS.md, "Rendering").

Renders the same scene with VTK 9's vtkFixedPointVolumeRayCastMapper (the CPU ray caster of
3D Slicer and ParaView) and with `fathom render`: the same volume (a `fathom unpack` of the
.fvb, so both read the same voxels), the same orthographic orbit framing as `fathom render
--frames orbit:N`, the same TF (ANCHORS.md's `bone` and `skin`, which are fathom's presets),
the same opacity correction (per 1 mm), the same Blinn-Phong weights and a headlight, and a
sample step equal to the smallest voxel spacing. It prints one line per case and writes
`results.json`:

- ms per frame, median (and min) over the orbit, VTK's first frame (which builds its gradient
  tables) apart; fathom's fast renderer and, for a few views, its reference renderer;
- each renderer's error against its own full-quality image, as `fathom compare` reads it
  (CIELUV ΔE_RMS and ΔE6): fathom's fast frames against `fathom render --reference`, VTK's
  frames against VTK at a tenth of the step;
- the cross-check: VTK's frames against fathom's reference. It says that both render one
  scene; it is not an error of either, since the two differ in their gradient estimates, their
  shading of flat regions and VTK's 8-bit frame buffer.

VTK composites the TF's linear-RGB colours, like fathom, and its 8-bit frame buffer is encoded
to sRGB here (fathom's PNGs are sRGB), so the two images are comparable pixel by pixel.

With `--volpack build/release/bench/volpack_peer` it also runs VolPack's shear-warp renderer
(Debian's libvolpack1-dev; bench/peers/volpack_peer.cpp) on the same scene, one thread as
VolPack has, with fathom at one thread beside it, and gives VolPack's classification time (its
cost of a TF change) and its error against fathom's reference (VolPack has no finer setting to
be its own reference).

Needs Debian's python3-vtk9, python3-numpy and xvfb (VTK's render window needs an X server;
run it under `xvfb-run -a`), unless `--no-vtk`. A benchmark for developers, not part of the
tests:

    xvfb-run -a /usr/bin/python3 bench/peers/render_peers.py build/release/cli/fathom \
        VOLUME.fvb -o peers/ [--tfs bone,skin] [--sizes 512,1024] [--views 36] [--threads 2] \
        [--volpack build/release/bench/volpack_peer] [--no-vtk] [--unshaded]
"""
import argparse
import json
import math
import os
import re
import statistics
import subprocess
import sys
import time

np = vtk = numpy_support = None


def load_vtk():
    """Imports VTK and numpy (only the VTK runs need them)."""
    global np, vtk, numpy_support
    try:
        import numpy as np
        import vtk
        from vtk.util import numpy_support
    except ImportError as e:
        sys.exit(f"render_peers.py: {e}: run it with Debian's /usr/bin/python3 after "
                 "`apt-get install python3-vtk9 python3-numpy xvfb`, or pass --no-vtk")


def srgb_to_linear(c):
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def hex_linear(h):
    return tuple(srgb_to_linear(int(h[i:i + 2], 16) / 255.0) for i in (1, 3, 5))


# fathom's presets as README.md gives them (HU; α per 1 mm; colours sRGB, blended in linear RGB).
WHITE = (1.0, 1.0, 1.0)
TFS = {
    "bone": {"alpha": [(200, 0.0), (700, 0.8)], "color": [(200, WHITE), (700, WHITE)]},
    "skin": {
        "alpha": [(-500, 0.0), (-300, 0.05), (-100, 0.2), (50, 0.05), (200, 0.05), (700, 0.8)],
        "color": [(-100, hex_linear("#e8b890")), (700, WHITE)],
    },
}


def read_nrrd(path):
    """A raw little-endian int16 NRRD as `fathom unpack` writes it (axis-aligned): its fields
    (fathom's key:=value lines included) and its voxels as vtkImageData. VTK's own NRRD reader
    is replaced by an MPI one in Debian's build, which fails without an MPI controller."""
    fields = {}
    with open(path, "rb") as f:
        while True:
            line = f.readline().decode("latin-1").rstrip("\n")
            if not line:
                break
            if ":=" in line:
                k, v = line.split(":=", 1)
            elif ": " in line:
                k, v = line.split(": ", 1)
            else:
                continue
            fields[k.strip()] = v.strip()
        offset = f.tell()
    if (fields.get("type"), fields.get("encoding"), fields.get("endian")) != ("int16", "raw",
                                                                             "little"):
        sys.exit(f"{path}: expected fathom unpack's raw little-endian int16 NRRD")
    dims = [int(x) for x in fields["sizes"].split()]
    rows = re.findall(r"\(([^)]*)\)", fields["space directions"])
    m = np.array([[float(x) for x in r.split(",")] for r in rows])
    if np.count_nonzero(m - np.diag(np.diag(m))):
        sys.exit(f"{path}: space directions: only axis-aligned volumes are supported")
    origin = [float(x) for x in re.findall(r"\(([^)]*)\)", fields["space origin"])[0].split(",")]
    voxels = np.fromfile(path, dtype="<i2", offset=offset)
    image = vtk.vtkImageData()
    image.SetDimensions(*dims)
    image.SetSpacing(*np.diag(m))
    image.SetOrigin(*origin)
    arr = numpy_support.numpy_to_vtk(voxels, deep=1, array_type=vtk.VTK_SHORT)
    image.GetPointData().SetScalars(arr)
    return fields, image


def orbit_camera(dims, spacing, origin, azimuth, width, height):
    """fathom's Camera::orbit at elevation 0, zoom 1 (core/src/camera.cpp), for an axis-aligned
    volume: the eye on the orbit, the target at the volume centre, the view framing the voxel
    faces' projected extent with a 2 % margin."""
    az = math.radians(math.fmod(azimuth, 360.0))
    toward_eye = np.array([math.sin(az), -math.cos(az), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(-toward_eye, up)
    right /= np.linalg.norm(right)
    centre = origin + spacing * (dims - 1) / 2.0
    half_w = half_h = 0.0
    for corner in range(8):
        ijk = np.array([dims[a] - 0.5 if corner >> a & 1 else -0.5 for a in range(3)])
        d = origin + spacing * ijk - centre
        half_w = max(half_w, abs(float(d @ right)))
        half_h = max(half_h, abs(float(d @ up)))
    radius = float(np.linalg.norm(spacing * dims)) / 2.0
    view_height = 2.04 * max(half_h, half_w / (width / height))
    return centre + toward_eye * (2.0 * radius + 1.0), centre, up, view_height


class VtkScene:
    def __init__(self, nrrd, tf, size, threads, step_vox, shade):
        header, image = read_nrrd(nrrd)
        slope = float(header.get("fathom_rescale_slope", "1"))
        intercept = float(header.get("fathom_rescale_intercept", "0"))
        stored = lambda hu: (hu - intercept) / slope
        self.dims = np.array(image.GetDimensions(), float)
        self.spacing = np.array(image.GetSpacing(), float)
        self.origin = np.array(image.GetOrigin(), float)
        opacity = vtk.vtkPiecewiseFunction()
        for v, a in TFS[tf]["alpha"]:
            opacity.AddPoint(stored(v), a)
        colour = vtk.vtkColorTransferFunction()
        for v, c in TFS[tf]["color"]:
            colour.AddRGBPoint(stored(v), *c)
        prop = vtk.vtkVolumeProperty()
        prop.SetScalarOpacity(opacity)
        prop.SetColor(colour)
        prop.SetScalarOpacityUnitDistance(1.0)
        prop.SetInterpolationTypeToLinear()
        if shade:
            prop.ShadeOn()
            prop.SetAmbient(0.3)
            prop.SetDiffuse(0.7)
            prop.SetSpecular(0.25)
            prop.SetSpecularPower(32)
        self.mapper = vtk.vtkFixedPointVolumeRayCastMapper()
        self.mapper.SetInputData(image)
        self.mapper.SetNumberOfThreads(threads)
        self.mapper.AutoAdjustSampleDistancesOff()
        self.mapper.LockSampleDistanceToInputSpacingOff()
        self.mapper.SetSampleDistance(step_vox * float(self.spacing.min()))
        self.mapper.SetImageSampleDistance(1.0)
        volume = vtk.vtkVolume()
        volume.SetMapper(self.mapper)
        volume.SetProperty(prop)
        self.renderer = vtk.vtkRenderer()
        self.renderer.AddVolume(volume)
        self.renderer.SetBackground(0, 0, 0)
        self.window = vtk.vtkRenderWindow()
        self.window.SetOffScreenRendering(1)
        self.window.SetSize(size, size)
        self.window.AddRenderer(self.renderer)
        self.size = size

    def render(self, azimuth, png=None):
        eye, target, up, view_height = orbit_camera(self.dims, self.spacing, self.origin,
                                                    azimuth, self.size, self.size)
        cam = self.renderer.GetActiveCamera()
        cam.ParallelProjectionOn()
        cam.SetFocalPoint(*target)
        cam.SetPosition(*eye)
        cam.SetViewUp(*up)
        cam.SetParallelScale(view_height / 2.0)
        self.renderer.ResetCameraClippingRange()
        t0 = time.perf_counter()
        self.window.Render()
        ms = (time.perf_counter() - t0) * 1e3
        if png:
            self.write_png(png)
        return ms

    def write_png(self, path):
        grab = vtk.vtkWindowToImageFilter()
        grab.SetInput(self.window)
        grab.SetInputBufferTypeToRGB()
        grab.ReadFrontBufferOff()
        grab.Update()
        img = grab.GetOutput()
        w, h, _ = img.GetDimensions()
        lin = numpy_support.vtk_to_numpy(img.GetPointData().GetScalars()).astype(float) / 255.0
        enc = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * np.power(lin, 1 / 2.4) - 0.055)
        out = vtk.vtkImageData()
        out.SetDimensions(w, h, 1)
        arr = numpy_support.numpy_to_vtk(np.round(enc * 255.0).astype(np.uint8), deep=1)
        arr.SetNumberOfComponents(3)
        out.GetPointData().SetScalars(arr)
        writer = vtk.vtkPNGWriter()
        writer.SetFileName(path)
        writer.SetInputData(out)
        writer.Write()


def compare(fathom, a, b):
    out = subprocess.run([fathom, "compare", a, b, "--json"], check=True, capture_output=True,
                         text=True).stdout
    j = json.loads(out)
    return j["delta_e_rms"], j["delta_e6"]


def fathom_orbit(fathom, fvb, tf, size, threads, views, step, shade, out, extra=()):
    stats = out + ".json"
    cmd = [fathom, "render", fvb, "--tf", tf, "--size", f"{size}x{size}", "--threads",
           str(threads), "--step", step, "--frames", f"orbit:{views}", "-o", out + ".png",
           "--stats", stats, *extra]
    if shade:
        cmd.append("--shade")
    subprocess.run(cmd, check=True, capture_output=True)
    with open(stats) as f:
        j = json.load(f)
    frames = j.get("frames", [j])
    return [fr["wall_ms"] for fr in frames], [out + (f"_{i:03d}.png" if views > 1 else ".png")
                                              for i in range(views)]


def volpack_orbit(peer, nrrd, tf, size, views, err_frames, shade, out):
    """VolPack's orbit through bench/volpack_peer: its JSON (frame, classification and normal
    times) and the PNGs of the error frames."""
    cmd = [peer, nrrd, "--tf", tf, "--size", str(size), "--views", str(views), "-o", out,
           "--save", ",".join(str(f) for f in err_frames)]
    if not shade:
        cmd.append("--unshaded")
    j = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    j["png"] = {f: os.path.join(out, f"volpack_{f:03d}.png") for f in err_frames}
    return j


def mean_errors(fathom, images, refs):
    pairs = [compare(fathom, a, b) for a, b in zip(images, refs)]
    return statistics.mean(p[0] for p in pairs), statistics.mean(p[1] for p in pairs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("fathom")
    ap.add_argument("fvb")
    ap.add_argument("-o", "--out", required=True)
    ap.add_argument("--tfs", default="bone,skin")
    ap.add_argument("--sizes", default="512,1024")
    ap.add_argument("--views", type=int, default=36)
    ap.add_argument("--error-views", type=int, default=4,
                    help="views of the orbit (evenly spaced) whose errors are measured")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--unshaded", action="store_true")
    ap.add_argument("--volpack", metavar="VOLPACK_PEER",
                    help="also run VolPack through this build's bench/volpack_peer (one thread), "
                         "with fathom at one thread beside it")
    ap.add_argument("--no-vtk", action="store_true", help="leave VTK out")
    args = ap.parse_args()
    if not args.no_vtk:
        load_vtk()
    checks = [("FATHOM", args.fathom), ("VOLUME.fvb", args.fvb)]
    if args.volpack:
        checks.append(("VOLPACK_PEER", args.volpack))
    for what, path in checks:
        if not os.path.isfile(path):
            sys.exit(f"render_peers.py: {what} '{path}' is not a file")
    os.makedirs(args.out, exist_ok=True)
    nrrd = os.path.join(args.out, "volume.nrrd")
    if not os.path.exists(nrrd):
        subprocess.run([args.fathom, "unpack", args.fvb, "--level", "16", "-o", nrrd], check=True,
                       capture_output=True)
    shade = not args.unshaded
    results = []
    for tf in args.tfs.split(","):
        for size in [int(s) for s in args.sizes.split(",")]:
            tag = f"{tf}_{size}"
            d = os.path.join(args.out, tag)
            os.makedirs(d, exist_ok=True)
            every = max(1, args.views // args.error_views)
            err_frames = list(range(0, args.views, every))[: args.error_views]
            azimuths = [360.0 * f / args.views for f in range(args.views)]
            # fathom first, then VTK, then fathom again: the machine's slow spells show.
            fast_ms, fast_png = fathom_orbit(args.fathom, args.fvb, tf, size, args.threads,
                                             args.views, "1vox", shade, os.path.join(d, "fast"))
            vtk_ms, vtk_png = [], {}
            if not args.no_vtk:
                scene = VtkScene(nrrd, tf, size, args.threads, 1.0, shade)
                for f, az in enumerate(azimuths):
                    png = os.path.join(d, f"vtk_{f:03d}.png") if f in err_frames else None
                    vtk_ms.append(scene.render(az, png))
                    if png:
                        vtk_png[f] = png
            volpack = None
            if args.volpack:
                volpack = volpack_orbit(args.volpack, nrrd, tf, size, args.views, err_frames,
                                        shade, d)
                fast1_ms, _ = fathom_orbit(args.fathom, args.fvb, tf, size, 1, args.views,
                                           "1vox", shade, os.path.join(d, "fast1"))
            fast2_ms, _ = fathom_orbit(args.fathom, args.fvb, tf, size, args.threads, args.views,
                                       "1vox", shade, os.path.join(d, "fast2"))
            vtk_ref = {}
            if not args.no_vtk:
                fine = VtkScene(nrrd, tf, size, args.threads, 0.1, shade)
                for f in err_frames:
                    vtk_ref[f] = os.path.join(d, f"vtkfine_{f:03d}.png")
                    fine.render(azimuths[f], vtk_ref[f])
            ref_png, ref_ms = {}, []
            for f in err_frames:
                ms, png = fathom_orbit(args.fathom, args.fvb, tf, size, args.threads, 1, "1vox",
                                       shade, os.path.join(d, f"ref_{f:03d}"),
                                       ["--reference", "--azimuth", str(azimuths[f])])
                ref_png[f], ref_ms = png[0], ref_ms + ms
            fast_err = mean_errors(args.fathom, [fast_png[f] for f in err_frames],
                                   [ref_png[f] for f in err_frames])
            row = {
                "tf": tf, "size": size, "shade": shade, "views": args.views,
                "threads": args.threads,
                "fast_ms_median": statistics.median(fast_ms),
                "fast_ms_min": min(fast_ms), "fast2_ms_median": statistics.median(fast2_ms),
                "reference_ms_median": statistics.median(ref_ms),
                "fast_vs_reference": fast_err,
            }
            line = (f"{tag}: fathom {row['fast_ms_median']:.1f} / {row['fast2_ms_median']:.1f} ms "
                    f"({args.threads} threads), dE_RMS/dE6 {fast_err[0]:.2f}/"
                    f"{100 * fast_err[1]:.2f}%")
            if not args.no_vtk:
                vtk_err = mean_errors(args.fathom, [vtk_png[f] for f in err_frames],
                                      [vtk_ref[f] for f in err_frames])
                cross = mean_errors(args.fathom, [vtk_png[f] for f in err_frames],
                                    [ref_png[f] for f in err_frames])
                row.update({
                    "vtk_first_ms": vtk_ms[0], "vtk_ms_median": statistics.median(vtk_ms[1:]),
                    "vtk_ms_min": min(vtk_ms[1:]), "vtk_vs_vtk_fine": vtk_err,
                    "vtk_vs_fathom_reference": cross,
                })
                line += (f"; VTK {row['vtk_ms_median']:.1f} ms (first {vtk_ms[0]:.0f}), ratio "
                         f"{row['vtk_ms_median'] / row['fast_ms_median']:.1f}x, VTK vs VTK fine "
                         f"{vtk_err[0]:.2f}/{100 * vtk_err[1]:.2f}%, VTK vs fathom ref "
                         f"{cross[0]:.2f}/{100 * cross[1]:.2f}%")
            if volpack:
                vp_cross = mean_errors(args.fathom, [volpack["png"][f] for f in err_frames],
                                       [ref_png[f] for f in err_frames])
                row.update({
                    "volpack_ms_median": statistics.median(volpack["frames_ms"]),
                    "volpack_ms_min": min(volpack["frames_ms"]),
                    "volpack_classify_ms": volpack["classify_ms"],
                    "volpack_normals_ms": volpack["normals_ms"],
                    "volpack_vs_fathom_reference": vp_cross,
                    "fast1_ms_median": statistics.median(fast1_ms),
                    "fast1_ms_min": min(fast1_ms),
                })
                line += (f"; VolPack {row['volpack_ms_median']:.1f} ms (classify "
                         f"{volpack['classify_ms']:.0f} ms) vs fathom 1 thread "
                         f"{row['fast1_ms_median']:.1f} ms, VolPack vs fathom ref "
                         f"{vp_cross[0]:.2f}/{100 * vp_cross[1]:.2f}%")
            results.append(row)
            print(line, flush=True)
    with open(os.path.join(args.out, "results.json"), "w") as f:
        json.dump(results, f, indent=2)


if __name__ == "__main__":
    sys.exit(main())
