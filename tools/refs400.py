#!/usr/bin/env python3
"""400×300 references of sdg-mirror-caustic for the equal-time presets vcm60 and bslc60
(issue #11 item 6, issue #13), their own error, and their validation against the independent
48×36 Mitsuba 3 references (refs/sdg_a1e3.exr, refs/sdg_a1e4.exr: 16 × 65536 spp, variance
channels).

Why this construction (docs/vcm.md, "References"):
* Estimator: `vcm` with its default radius schedule (r_0 = 0.003 × scene radius, a = 0.75),
  which is consistent (the radius shrinks with the passes, so merging's O(r²) bias vanishes) and
  by far the lowest-variance estimator of the caustic seen in the mirror (docs/vcm.md's tables).
  It is biased at any finite pass count, so its bias is *measured* here instead of assumed away:
  the image mean and per-block Z-tests against Mitsuba's path tracer (an independent, unbiased
  renderer) at 48×36 decide whether the reference may serve to judge `vcm`/`bslcvcm` too.
* Own error: two independent halves (different seeds, the same settings). With A, B the halves
  (n_A, n_B samples per pixel) and R = (n_A A + n_B B)/(n_A + n_B) the reference,
  E[(A − B)²] = Var A + Var B, so the expected squared error of R is
  E[(A − B)²] · n_A n_B / (n_A + n_B)² (variance ∝ 1/n); `own_relmse` is that, divided by
  R² + ε (ε = 0.01, bslc compare's relMSE), averaged over pixels and channels: what the
  reference's noise adds to every method's relMSE measured against it. It must be ≪ the best
  method's relMSE at 60 s (≈ 0.03–0.07).
* Validation: the scene's filter is a box, so the image mean does not depend on the resolution
  (same camera, same 4:3 aspect ratio) and each 48×36 pixel is the area-weighted average of the
  400×300 pixels it covers (400/48 = 8⅓ fine pixels per coarse pixel: fine pixels straddling a
  coarse edge are split by covered area). Per coarse pixel and channel
  z = (D − M)/√(var_D + var_M), var_M from Mitsuba's variance channels, var_D = Σ w² var_p from
  bslc's per-pixel variance of the mean times a factor k that accounts for the correlation
  between neighbouring pixels (light tracing and merging splat one light path into many pixels),
  k calibrated from the halves: k = mean (D_A − D_B)² / mean (var_{D_A} + var_{D_B}).
  Reported: the fraction of |z| < 3.29 (two-sided 0.1 %), mean z², and the image-mean ratio
  with its z.

Subcommands
  render ALPHA [--time S | --spp N] [--seeds 101,202] [--resume]
      Renders the two halves of ALPHA (1e-4, 1e-3, 1e-2) into out/refs400/, one process with
      one thread per half (same seed → same image on any thread count), under `nice -n 19`,
      with checkpoints (--resume continues them to the new --time/--spp total).
  combine ALPHA
      Writes refs/sdg400_aALPHA.exr (R, G, B as half floats) and prints the halves' sample counts and the reference's own relMSE.
  validate ALPHA [--compare IMG ...]
      Prints the validation against refs/sdg_aALPHA.exr (α = 1e-4, 1e-3; no 48×36 Mitsuba
      reference exists at 1e-2).
  all ALPHA ...
      combine + validate, and records the figures in out/refs400/summary.json.
  selftest
      Checks the area-weighted resampling (partition of unity, mean kept, a straddling pixel).

Requirements: numpy and Mitsuba 3 (for EXR I/O: `pip install mitsuba==3.9.1`); the binary is
$BSLC or target/release/bslc.
"""

import argparse
import json
import os
import subprocess
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE = "scenes/sdg-mirror-caustic/scene.xml"
W, H = 400, 300
MAX_DEPTH = 12
EPS = 0.01  # bslc compare's relMSE ε
OUT = os.path.join(ROOT, "out", "refs400")
TAGS = {"1e-4": ("0.0001", "a1e4"), "1e-3": ("0.001", "a1e3"), "1e-2": ("0.01", "a1e2")}
Z_CRIT = 3.29  # two-sided 0.1 %


def mi_mod():
    import mitsuba as mi
    if not mi.variant():
        mi.set_variant("scalar_rgb")
    return mi


def read_exr(path):
    """(channels name -> (H, W) float64 array, metadata dict)."""
    mi = mi_mod()
    b = mi.Bitmap(path)
    arr = np.array(b, dtype=np.float64)
    names = [b.struct_()[i].name for i in range(b.channel_count())]
    meta = {}
    md = b.metadata()
    for k in ("spp", "seed", "integrator", "render_time"):
        if k in md:
            meta[k] = md[k]
    return {n: arr[:, :, i] for i, n in enumerate(names)}, meta


def rgb(ch, prefix=""):
    return np.stack([ch[prefix + c] for c in "RGB"], axis=2)


def write_ref(path, mean, meta):
    """R, G, B as half floats (relative rounding 2^-11: adds ~1e-7 to a relMSE). No variance
    channels: half floats cannot hold the small variances, and per-pixel variances of a
    merging estimator ignore the pixels' correlation (see `validate`)."""
    mi = mi_mod()
    b = mi.Bitmap(mean.astype(np.float16), pixel_format=mi.Bitmap.PixelFormat.RGB)
    for k, v in meta.items():
        b.metadata()[k] = str(v)
    b.write(path)


def half_path(alpha, seed, ext="exr"):
    return os.path.join(OUT, "sdg400_%s_s%d.%s" % (TAGS[alpha][1], seed, ext))


def bslc_bin():
    return os.environ.get("BSLC") or os.path.join(ROOT, "target", "release", "bslc")


def cmd_render(a):
    os.makedirs(OUT, exist_ok=True)
    procs = []
    for seed in a.seeds:
        ck = half_path(a.alpha, seed, "ckpt")
        budget = ["--time", str(a.time)] if a.spp is None else ["--spp", str(a.spp)]
        if a.resume:
            c = [bslc_bin(), "render", "--resume", ck] + budget + ["-q"]
        else:
            c = [bslc_bin(), "render", os.path.join(ROOT, SCENE),
                 "-D", "mirror_alpha=" + TAGS[a.alpha][0], "-D", "resx=%d" % W,
                 "-D", "resy=%d" % H, "--max-depth", str(MAX_DEPTH), "--integrator", "vcm",
                 "--threads", "1", "--seed", str(seed), "--variance", "-q",
                 "--checkpoint", ck, "--checkpoint-every", "120",
                 "-o", half_path(a.alpha, seed)] + budget
        print(" ".join(c), flush=True)
        procs.append(subprocess.Popen(["nice", "-n", "19"] + c))
    rc = [p.wait() for p in procs]
    if any(rc):
        sys.exit("render failed: exit codes %s" % rc)


def halves(alpha, seeds):
    out = []
    for s in seeds:
        p = half_path(alpha, s)
        if not os.path.exists(p):
            sys.exit("missing half %s (run `render %s` first)" % (p, alpha))
        ch, meta = read_exr(p)
        out.append((rgb(ch), rgb(ch, "variance."), int(meta.get("spp", "0")), meta))
    return out


def combine(alpha, seeds):
    (a, va, na, _), (b, vb, nb, _) = halves(alpha, seeds)
    if na <= 0 or nb <= 0:
        sys.exit("halves lack their spp metadata")
    n = na + nb
    r = (na * a + nb * b) / n
    var = (na * na * va + nb * nb * vb) / (n * n)
    d2 = (a - b) ** 2
    own = float(np.mean(d2 * (na * nb / n / n) / (r * r + EPS)))
    # The halves' relMSE against each other, for the record (≈ 2 × a half's own error).
    return {"a": a, "b": b, "va": va, "vb": vb, "na": na, "nb": nb, "r": r, "var": var,
            "own_relmse": own,
            "halves_relmse": float(np.mean(d2 / (r * r + EPS))),
            "mean": float(r.mean())}


def box_weights(fine, coarse):
    """(coarse, fine) matrix: the fraction of coarse pixel i covered by fine pixel j."""
    s = fine / coarse
    m = np.zeros((coarse, fine))
    for i in range(coarse):
        lo, hi = i * s, (i + 1) * s
        for j in range(int(np.floor(lo)), min(fine, int(np.ceil(hi)))):
            m[i, j] = max(0.0, min(hi, j + 1) - max(lo, j)) / s
    return m


def down(img, wy, wx, square=False):
    """Area-weighted box resampling of an (H, W, 3) image; square: apply w² (for variances)."""
    if square:
        wy, wx = wy * wy, wx * wx
    return np.einsum("ih,hwc,jw->ijc", wy, img, wx)


def selftest():
    """The resampling: rows are partitions of unity, every fine pixel is spent exactly once
    (columns sum to coarse/fine), and a random image keeps its mean."""
    wy, wx = box_weights(H, 36), box_weights(W, 48)
    for w, fine, coarse in ((wy, H, 36), (wx, W, 48)):
        assert np.allclose(w.sum(axis=1), 1.0), "rows"
        assert np.allclose(w.sum(axis=0), coarse / fine), "columns"
    img = np.random.default_rng(1).random((H, W, 3))
    assert np.isclose(down(img, wy, wx).mean(), img.mean())
    # A fine pixel straddling a coarse edge: pixel 8 of 400 covers [8, 9); coarse pixel 0 ends
    # at 8⅓, so a third of it (weight (1/3)/(25/3) = 0.04) goes to coarse pixel 0.
    assert np.isclose(wx[0, 8], 0.04) and np.isclose(wx[1, 8], (2 / 3) / (25 / 3))
    print("selftest ok")


def validate(c, alpha, compare_with=()):
    ref = os.path.join(ROOT, "refs", "sdg_%s.exr" % TAGS[alpha][1])
    if not os.path.exists(ref):
        return None
    ch, _ = read_exr(ref)
    m, vm = rgb(ch), rgb(ch, "variance.")
    hh, ww = m.shape[:2]
    wy, wx = box_weights(H, hh), box_weights(W, ww)
    da, db = down(c["a"], wy, wx), down(c["b"], wy, wx)
    vda, vdb = down(c["va"], wy, wx, True), down(c["vb"], wy, wx, True)
    k = float(np.mean((da - db) ** 2) / np.mean(vda + vdb))
    d = down(c["r"], wy, wx)
    vd = k * down(c["var"], wy, wx, True)
    # Floor: differences below 1e-4 of the image mean are not significant (near-black blocks
    # where both images hold ~1e-7 and the variances ~1e-18 would give |z| ~ 80).
    floor = (1e-4 * m.mean()) ** 2
    z = (d - m) / np.sqrt(vd + vm + floor)
    # Image means: every coarse pixel is an average of fine ones, so mean(D) = mean(R). Its
    # standard error takes the coarse pixels as independent and the three channels as fully
    # correlated (the scene is grey: conservative).
    sd = (np.sqrt(vd).mean(axis=2) ** 2 + np.sqrt(vm).mean(axis=2) ** 2).sum()
    mz = (d.mean() - m.mean()) / np.sqrt(sd / (hh * ww) ** 2)
    # Typical block discrepancy (median |log ratio| over blocks brighter than a third of the
    # image mean), also for other 400×300 images (--compare): if an unbiased estimator (e.g.
    # `bslc`) differs from Mitsuba's blocks as much as the reference does, the disagreement is
    # not the reference's merging bias.
    lit = m.mean(axis=2) > m.mean() / 3

    def typical(img):
        di = down(img, wy, wx).mean(axis=2)
        return {"vs_mitsuba": float(np.median(np.abs(np.log(di[lit] / m.mean(axis=2)[lit])))),
                "vs_reference": float(np.median(np.abs(np.log(
                    di[lit] / d.mean(axis=2)[lit]))))}

    others = {os.path.basename(p): typical(rgb(read_exr(p)[0])) for p in compare_with}
    return {"mitsuba": os.path.relpath(ref, ROOT), "res": [ww, hh],
            "typical_block_dev": {"reference": typical(c["r"])["vs_mitsuba"],
                                  "halves": float(np.median(np.abs(np.log(
                                      da.mean(axis=2)[lit] / db.mean(axis=2)[lit])))),
                                  "others": others},
            "correlation_factor_k": k,
            "z_pass_fraction": float(np.mean(np.abs(z) < Z_CRIT)),
            "z_expected_pass": 0.999,
            "mean_z2": float(np.mean(z * z)),
            "worst_z": float(np.abs(z).max()),
            "mean_ratio": float(d.mean() / m.mean()),
            "mean_z": float(mz),
            "blocks_relmse_vs_mitsuba": float(np.mean((d - m) ** 2 / (m * m + EPS)))}


def report(alpha, c, v):
    print("alpha %s: halves %d + %d spp, reference mean %.5f" % (alpha, c["na"], c["nb"], c["mean"]))
    print("  own relMSE of the reference (from the halves): %.5f (halves vs each other %.5f)"
          % (c["own_relmse"], c["halves_relmse"]))
    if v is None:
        print("  no 48x36 Mitsuba reference at this alpha: no validation")
        return
    print("  vs %s (%dx%d): mean ratio %.4f (z %+.2f); per-pixel |z| < %.2f: %.2f %% "
          "(expected %.1f %%), mean z^2 %.3f, worst |z| %.2f; pixel correlation factor k %.2f"
          % (v["mitsuba"], v["res"][0], v["res"][1], v["mean_ratio"], v["mean_z"], Z_CRIT,
             100 * v["z_pass_fraction"], 100 * v["z_expected_pass"], v["mean_z2"],
             v["worst_z"], v["correlation_factor_k"]))
    t = v["typical_block_dev"]
    print("  typical block deviation (median |log ratio|, lit blocks): reference vs Mitsuba "
          "%.4f, half vs half %.4f" % (t["reference"], t["halves"]))
    for name, o in t["others"].items():
        print("    %s: vs Mitsuba %.4f, vs reference %.4f" % (name, o["vs_mitsuba"],
                                                            o["vs_reference"]))


def cmd_all(a, write=True, check=True):
    summary_path = os.path.join(OUT, "summary.json")
    summary = json.load(open(summary_path)) if os.path.exists(summary_path) else {}
    for alpha in a.alphas:
        c = combine(alpha, a.seeds)
        v = validate(c, alpha, a.compare) if check else None
        if write:
            out = os.path.join(ROOT, "refs", "sdg400_%s.exr" % TAGS[alpha][1])
            write_ref(out, c["r"], {
                "integrator": "vcm", "spp": c["na"] + c["nb"],
                "halves": "seeds %s, %d + %d spp" % (a.seeds, c["na"], c["nb"]),
                "own_relmse": "%.6f" % c["own_relmse"], "made_by": "tools/refs400.py"})
            print("wrote %s (%d bytes)" % (os.path.relpath(out, ROOT), os.path.getsize(out)))
        report(alpha, c, v)
        summary[alpha] = {"spp": [c["na"], c["nb"]], "seeds": a.seeds, "mean": c["mean"],
                          "own_relmse": c["own_relmse"], "halves_relmse": c["halves_relmse"],
                          "validation": v}
    os.makedirs(OUT, exist_ok=True)
    with open(summary_path, "w") as f:
        json.dump(summary, f, indent=1)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("render")
    r.add_argument("alpha", choices=sorted(TAGS))
    g = r.add_mutually_exclusive_group(required=True)
    g.add_argument("--time", type=float)
    g.add_argument("--spp", type=int)
    r.add_argument("--resume", action="store_true")
    for name in ("combine", "validate", "all"):
        s = sub.add_parser(name)
        s.add_argument("alphas", nargs="+", choices=sorted(TAGS))
    for name in ("validate", "all"):
        sub.choices[name].add_argument(
            "--compare", nargs="*", default=[],
            help="other 400x300 images (e.g. an unbiased bslc run) for the block diagnostic")
    for s in sub.choices.values():
        s.add_argument("--seeds", type=lambda t: [int(x) for x in t.split(",")],
                       default=[101, 202])
    sub.add_parser("selftest")
    a = p.parse_args()
    if a.cmd == "selftest":
        selftest()
        return
    if len(a.seeds) != 2:
        sys.exit("--seeds takes two seeds (the two halves)")
    if a.cmd == "render":
        cmd_render(a)
    elif a.cmd == "combine":
        cmd_all(a, write=True, check=False)
    elif a.cmd == "validate":
        cmd_all(a, write=False, check=True)
    else:
        cmd_all(a)


if __name__ == "__main__":
    main()
