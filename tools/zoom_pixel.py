#!/usr/bin/env python3
"""Writes a copy of a Mitsuba 3 scene whose perspective camera is zoomed onto one pixel (or a
small pixel window) of the original film, so that a rare, tiny feature in that pixel can be
estimated with many samples without rendering the whole frame.

Why: a pixel whose value comes from rare events (e.g. sdg-mirror-caustic at GGX alpha = 1e-3,
pixel x 22 y 12: ~1.2e-4 hits per sample, each worth ~1e4) needs ~1e6 samples *in that pixel*
to be compared; at the full resolution that is 1e6 spp for the whole frame. The zoomed camera
keeps the eye-subpath sampling of that pixel (same origin, same directions up to the tiny
re-projection), so integrators can be compared on it cheaply. Note that it changes the camera's
area density and the pixel count, i.e. the bidirectional MIS weights and N_L: it compares
estimators, it does not reproduce the full-frame weights.

Assumptions (checked, else an error): one <lookat origin target up> sensor transform, a <float
name="fov"> and optional <string name="fov_axis"> ("x", "y" or "smaller"; default "x"), and the
original resolution given on the command line (the film may use $resx/$resy defaults).

Usage: zoom_pixel.py SCENE.xml WIDTH HEIGHT PX PY [--extent PIXELS] -o OUT.xml
  PX, PY: pixel (column, row from the top; fractional values select a window centre, e.g.
  21.5 13.5 with --extent 4 is the 4x4 block x 20..23, y 12..15); --extent: side of the zoomed
  window in original pixels (default 1.5, a margin around one pixel). Render the result at a
  small square resolution (e.g. --res 8x8) with the film's `fov_axis` left as written.
"""
import argparse
import math
import os
import re
import sys


def vec(s):
    v = [float(c) for c in s.replace(",", " ").split()]
    if len(v) != 3:
        raise ValueError(f"expected 3 components, got {s!r}")
    return v


def sub(a, b):
    return [x - y for x, y in zip(a, b)]


def add(a, b):
    return [x + y for x, y in zip(a, b)]


def scale(a, s):
    return [x * s for x in a]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def norm(a):
    n = math.sqrt(sum(x * x for x in a))
    if not n > 0:
        raise ValueError("degenerate camera vector")
    return [x / n for x in a]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene")
    ap.add_argument("width", type=int)
    ap.add_argument("height", type=int)
    ap.add_argument("px", type=float)
    ap.add_argument("py", type=float)
    ap.add_argument("--extent", type=float, default=1.5)
    ap.add_argument("-o", "--output", required=True)
    a = ap.parse_args()
    if a.width <= 0 or a.height <= 0 or not a.extent > 0:
        sys.exit("error: width, height and extent must be positive")
    src = open(a.scene).read()
    look = re.findall(r'<lookat\s+origin="([^"]+)"\s+target="([^"]+)"\s+up="([^"]+)"\s*/>', src)
    fov = re.findall(r'<float\s+name="fov"\s+value="([^"]+)"\s*/>', src)
    if len(look) != 1 or len(fov) != 1:
        sys.exit("error: expected exactly one <lookat origin target up/> and one fov float")
    axis_m = re.findall(r'<string\s+name="fov_axis"\s+value="([^"]+)"\s*/>', src)
    axis = axis_m[0] if axis_m else "x"
    try:
        o, t, up = (vec(s) for s in look[0])
        fov_deg = float(fov[0])
    except ValueError as e:
        sys.exit(f"error: {e}")
    aspect = a.width / a.height
    if axis == "smaller":
        axis = "x" if a.width < a.height else "y"
    if axis not in ("x", "y"):
        sys.exit(f"error: unsupported fov_axis {axis!r}")
    # Half extents of the image plane at unit distance.
    tf = math.tan(math.radians(fov_deg) / 2)
    hx, hy = (tf, tf / aspect) if axis == "x" else (tf * aspect, tf)
    f = norm(sub(t, o))
    right = norm(cross(f, up))
    upn = cross(right, f)
    u = ((a.px + 0.5) / a.width * 2 - 1) * hx
    v = (1 - (a.py + 0.5) / a.height * 2) * hy
    d = add(f, add(scale(right, u), scale(upn, v)))
    length = math.sqrt(sum(x * x for x in d))
    pixel = 2 * hx / a.width  # pixel side on the unit-distance plane
    new_fov = 2 * math.degrees(math.atan(pixel * a.extent / 2 / length))
    target = add(o, d)
    tgt = ", ".join(f"{x:.6f}" for x in target)
    out = re.sub(r'(<lookat\s+origin="[^"]+"\s+target=")[^"]+(")', rf"\g<1>{tgt}\g<2>", src)
    out = re.sub(r'(<float\s+name="fov"\s+value=")[^"]+(")', rf"\g<1>{new_fov:.6f}\g<2>", out)
    # The zoomed film is square: every fov axis then means the same, so it is kept as written.
    # Relative mesh paths resolve against the output's directory: write next to the original.
    if os.path.dirname(os.path.abspath(a.output)) != os.path.dirname(os.path.abspath(a.scene)):
        print("note: relative file references resolve against the output's directory", file=sys.stderr)
    with open(a.output, "w") as fh:
        fh.write(out)
    print(f"fov {new_fov:.6f} deg, target {target}")


if __name__ == "__main__":
    main()
