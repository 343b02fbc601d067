#!/usr/bin/env python3
"""Differential fuzz of the fast renderer against the reference renderer (the oracle).

Renders random frames of the given .fvb files twice through `fathom render`: with the fast
renderer (--fixed-step, so both take the same samples) and with --reference on the same pool
(the same --budget, --lod, --interp and --view-lod), then judges each pair with
`fathom compare --json` against issue 5's tolerance: ΔE_RMS < 0.5 and ΔE6 = 0. Cameras are
orbits (axis-aligned and odd angles, zooms, perspective) or explicit eyes inside or beside the
volume (placed with `fathom info --json`); orbits (--frames) are compared frame by frame. Each
failure is printed with both command lines, so it can be rerun by hand.

A developer's tool, not part of CI (a round of 100 frames takes minutes). Usage:

    tests/fuzz/render_diff.py FATHOM_EXE VOLUME.fvb [VOLUME.fvb ...] [--frames N] [--seed S]

Known, by design, and shown by a tiny change of angle making the frame agree (BENCHMARKS.md,
sessions 31-32):
- `nearest` is discontinuous at block faces, so rays that run exactly along a face (the middle
  column of odd image sizes at azimuth 0/90/180/270, rays along an axis at elevation ±90) may
  pick the other side in float than in double;
- early termination is a threshold: a ray whose opacity lands on it stops a sample sooner in
  one renderer's rounding than in the other's, which shows at single pixels with
  --early-termination well below the default 0.99 and long steps.
"""
import argparse
import json
import os
import random
import shlex
import subprocess
import sys
import tempfile

PRESETS = ["bodybag", "skin", "bone", "vessels", "soft"]
INTERP = ["nearest", "min", "split", "max"]
BUDGETS = ["64KiB", "256KiB", "1MiB", "4MiB", "4GiB"]
ISAS = ["", "scalar", "sse42", "avx2", "avx512"]


def volume_box(fathom, vol):
    """The volume's geometry from `fathom info --json`: a function from fractions of its index
    extent (0..1 per axis) to patient coordinates (mm)."""
    p = subprocess.run([fathom, "info", vol, "--json"], capture_output=True, text=True, check=True)
    j = json.loads(p.stdout)
    dims, sp, org, d = j["dims"], j["spacing_mm"], j["origin_mm"], j["direction"]
    flat = [x for row in d for x in row] if isinstance(d[0], list) else d

    def at(f):
        idx = [f[a] * (dims[a] - 1) * sp[a] for a in range(3)]
        return [org[r] + sum(flat[3 * r + c] * idx[c] for c in range(3)) for r in range(3)]
    return at


def random_frame(rng, box, interps):
    """Arguments shared by both renderers, and the fast renderer's own."""
    shared = ["--tf", rng.choice(PRESETS)]
    w, h = rng.choice([(61, 97), (64, 64), (97, 61), (128, 80), (33, 33)])
    shared += ["--size", f"{w}x{h}"]
    if rng.random() < 0.15:
        # A camera inside (or just beside) the volume, looking at another point of it.
        eye = box([rng.uniform(-0.1, 1.1) for _ in range(3)])
        target = box([rng.uniform(0.2, 0.8) for _ in range(3)])
        if max(abs(a - b) for a, b in zip(eye, target)) < 1e-3:
            target[0] += 10
        shared += ["--eye", ",".join(f"{v:.4f}" for v in eye),
                   "--target", ",".join(f"{v:.4f}" for v in target),
                   "--perspective", f"{rng.choice([45, 90, 120]):g}"]
        if abs(eye[0] - target[0]) < 1e-6 and abs(eye[1] - target[1]) < 1e-6:
            shared += ["--up", "0,1,0"]
    else:
        az = rng.choice([0, 90, 180, 270, 45, 360 + 17.5, rng.uniform(-400, 400)])
        el = rng.choice([90, -90, 0, rng.uniform(-90, 90)])
        shared += ["--azimuth", f"{az:.3f}", "--elevation", f"{el:.3f}"]
        shared += ["--zoom", f"{rng.choice([0.5, 1, 1, 2, 3.5]):g}"]
        if rng.random() < 0.25:
            shared += ["--perspective", f"{rng.choice([20, 45, 90]):g}"]
    shared += ["--step", rng.choice(["0.1vox", "0.25vox", "0.5vox", "1vox", "3mm"])]
    mip = rng.random() < 0.15
    if mip:
        shared += ["--mip"]
    elif rng.random() < 0.5:
        shared += ["--shade"]
    if rng.random() < 0.3:
        shared += ["--early-termination", f"{rng.choice([0.5, 0.9, 1]):g}"]
    shared += ["--budget", rng.choice(BUDGETS), "--interp", rng.choice(interps)]
    if rng.random() < 0.2:
        shared += ["--lod", rng.choice(["rece", "uni"])]
    if rng.random() < 0.25:
        shared += ["--view-lod"]
    fast = ["--fixed-step"]
    if rng.random() < 0.2:
        fast += ["--skip", "embree"]
    if rng.random() < 0.2:
        fast += ["--no-bricks"]
    if rng.random() < 0.3:
        fast += ["--threads", str(rng.choice([1, 2, 7]))]
    return shared, fast, rng.choice(ISAS)


def run(cmd, env=None):
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    return p.returncode, p.stderr.strip()


def compare(fathom, a, b):
    p = subprocess.run([fathom, "compare", a, b, "--json"], capture_output=True, text=True)
    if p.returncode != 0:
        return None
    return json.loads(p.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("fathom")
    ap.add_argument("volumes", nargs="+")
    ap.add_argument("--frames", type=int, default=50, help="random frames per volume")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--orbits", type=float, default=0.1, help="share of frames that are orbits")
    ap.add_argument("--interps", default=",".join(INTERP), help="the --interp values to draw from")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    work = tempfile.mkdtemp(prefix="render_diff-")
    failures = checked = refused = 0
    for vol in args.volumes:
        box = volume_box(args.fathom, vol)
        for i in range(args.frames):
            shared, fast, isa = random_frame(rng, box, args.interps.split(","))
            orbit = rng.random() < args.orbits and "--eye" not in shared
            if orbit:
                shared += ["--frames", f"orbit:{rng.choice([3, 4, 5])}"]
            stem = os.path.join(work, f"{os.getpid()}_{i}")
            env = dict(os.environ)
            if isa:
                env["FATHOM_ISA"] = isa
            cmd_fast = [args.fathom, "render", vol, *shared, *fast, "-o", stem + "_fast.png"]
            cmd_ref = [args.fathom, "render", vol, *shared, "--reference", "-o", stem + "_ref.png"]
            rc_f, err_f = run(cmd_fast, env)
            rc_r, err_r = run(cmd_ref)
            if rc_f != 0 or rc_r != 0:
                if rc_f != rc_r:
                    failures += 1
                    print(f"FAIL exit codes differ ({rc_f} fast, {rc_r} reference)\n  {err_f}\n  {err_r}")
                else:
                    refused += 1  # e.g. a budget too small for this view: both refuse
                continue
            pairs = []
            if orbit:
                n = int(shared[shared.index("--frames") + 1].split(":")[1])
                pairs = [(f"{stem}_fast_{k:03d}.png", f"{stem}_ref_{k:03d}.png") for k in range(n)]
            else:
                pairs = [(stem + "_fast.png", stem + "_ref.png")]
            for k, (a, b) in enumerate(pairs):
                d = compare(args.fathom, a, b)
                checked += 1
                bad = d is None or d["delta_e_rms"] >= 0.5 or d["delta_e6"] > 0
                if bad:
                    failures += 1
                    what = "no comparison" if d is None else (
                        f"ΔE_RMS {d['delta_e_rms']:.3f}, ΔE6 {100 * d['delta_e6']:.3f} %, "
                        f"ΔE_max {d['delta_e_max']:.1f}")
                    frame = f" frame {k}" if orbit else ""
                    print(f"FAIL{frame}: {what}\n  " + (f"FATHOM_ISA={isa} " if isa else "") +
                          shlex.join(cmd_fast) + "\n  " + shlex.join(cmd_ref), flush=True)
                for f in (a, b):
                    if os.path.exists(f):
                        os.remove(f)
    print(f"{checked} frames compared, {failures} failures, {refused} refused by both")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
