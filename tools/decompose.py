#!/usr/bin/env python3
"""Error decomposition of a bdpt-family render by technique and path class (issue #11 item 4;
docs/culling.md, "What culling leaves: error by technique and path class").

The renderer's `decompose` option (crates/core/src/integrator/bdpt/decompose.rs) writes, beside
the image X, channels that sum to it: per technique (dec_hit, dec_nee, dec_conn, dec_cull; light
tracing, t = 1, is the remainder X − Σ dec_*, because splats cannot be AOVs) and per path class
(cls_<signature>, E…L from the eye, D diffuse/rough, G culling-eligible glossy, S delta; plus
cls_other; light tracing again the remainder, row "lt (unlabelled)").

With K independent seeds at a fixed spp, X^k = Σ_c X_c^k, m_c the seed mean of component c and
w = 1/(R² + ε) (ε = 0.01, the relMSE of crates/imageio/src/metrics.rs, averaged over pixels and
channels), the measured relMSE of the K images splits exactly into
    mean_k ⟨w (X^k − R)²⟩ = Σ_c ⟨w Var_c⟩ + ⟨w Σ_{c≠c'} Cov_{cc'}⟩ + ⟨w (m − R)²⟩
with Var_c, Cov the per-pixel (co)variances over the K seeds (divisor K) and ⟨·⟩ the mean over
pixels and channels: a component's *share* is ⟨w Var_c⟩ / relMSE, "covariance" the cross terms,
"bias+mean" the last term (the reference's error plus the K-seed mean's own variance, 1/K of the
total). At one integrator and a fixed spp every variance term scales as 1/spp, so the shares are
also the shares at equal time. Stability: the shares from the two disjoint halves of the seeds.
Heavy tails: the pixels with the top 0.1 % of per-pixel error, their share of the relMSE, and for
each the component with the largest ⟨w Var_c⟩ in that pixel.

Usage
  tools/decompose.py render --alpha 1e-4 --spp 32 --seeds 8 [--integrator bslc] [--depth 5]
                     [--prefix EG] [--heuristic power]
  tools/decompose.py analyze --alpha 1e-4 --spp 32 --seeds 8 [--integrator bslc] [--json F]
Images go to out/decompose/<integrator>_a<alpha>_spp<spp>/seed<k>.exr (seeds 1..K), rendered one
after another under `nice -n 19` with $BSLC or target/release/bslc, from a copy of
scenes/sdg-mirror-caustic with `decompose` set in its integrator. The reference is
refs/sdg400_a<alpha>.exr (400×300). Extra renderer arguments: --extra "ARG ...".
Requirements: numpy, Mitsuba 3 (EXR reading).
"""

import argparse
import json
import os
import shutil
import subprocess
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE_DIR = os.path.join(ROOT, "scenes", "sdg-mirror-caustic")
REFS = {"1e-4": ("0.0001", "refs/sdg400_a1e4.exr"), "1e-3": ("0.001", "refs/sdg400_a1e3.exr")}
W, H = 400, 300
EPS = 0.01
TECHS = ["dec_hit", "dec_nee", "dec_conn", "dec_cull"]
MAX_DEPTH = 12


def bslc_bin():
    return os.environ.get("BSLC", os.path.join(ROOT, "target", "release", "bslc"))


def out_dir(a):
    tag = "" if a.depth == 5 and not a.prefix else "_d%d%s" % (a.depth, a.prefix)
    if a.heuristic != "balance":
        tag += "_" + a.heuristic
    return os.path.join(ROOT, "out", "decompose",
                        "%s_a%s_spp%d%s" % (a.integrator, a.alpha, a.spp, tag))


def read_layers(path):
    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    return {name: np.array(b, dtype=np.float64) for name, b in mi.Bitmap(path).split()}


def scene_copy(a):
    """A copy of the scene directory whose integrator has `decompose` (meshes alongside)."""
    dst = os.path.join(out_dir(a), "scene")
    if os.path.exists(dst):
        shutil.rmtree(dst)
    shutil.copytree(SCENE_DIR, dst)
    xml = os.path.join(dst, "scene.xml")
    with open(xml) as f:
        s = f.read()
    anchor = '<integer name="max_depth" value="$max_depth" />'
    if anchor not in s:
        sys.exit("scene.xml: integrator block not found")
    extra = '\n\t\t<boolean name="decompose" value="true" />' \
        '\n\t\t<integer name="decompose_depth" value="%d" />' % a.depth
    if a.heuristic != "balance":
        extra += '\n\t\t<string name="heuristic" value="%s" />' % a.heuristic
    if a.prefix:
        extra += '\n\t\t<string name="decompose_prefix" value="%s" />' % a.prefix
    s = s.replace(anchor, anchor + extra, 1)
    with open(xml, "w") as f:
        f.write(s)
    return xml


def render(a):
    xml = scene_copy(a)
    for k in range(1, a.seeds + 1):
        out = os.path.join(out_dir(a), "seed%d.exr" % k)
        c = ["nice", "-n", "19", bslc_bin(), "render", xml, "-D", "mirror_alpha=" + REFS[a.alpha][0],
             "-D", "resx=%d" % W, "-D", "resy=%d" % H, "--max-depth", str(MAX_DEPTH),
             "--integrator", a.integrator, "--spp", str(a.spp), "--seed", str(k), "-q",
             "-o", out] + a.extra.split()
        print(" ".join(c), flush=True)
        subprocess.run(c, check=True)


def components(layers):
    """(technique parts, class parts): name → H×W×3, each family summing to the image."""
    img = layers["<root>"]
    tech = {t[4:]: layers[t] for t in TECHS}
    tech["lt"] = img - sum(tech.values())
    cls = {n[4:]: v for n, v in layers.items() if n.startswith("cls_")}
    cls["lt (unlabelled)"] = img - sum(cls.values())
    return img, tech, cls


def shares(imgs, parts, ref):
    """Exact split of the K-image relMSE (module docs) for one family of parts."""
    w = 1.0 / (ref * ref + EPS)
    x = np.stack(imgs)
    m = x.mean(0)
    total = float((w * (x - ref) ** 2).mean())
    rows = {}
    var_sum = 0.0
    pix_var = {}
    for name, p in parts.items():
        p = np.stack(p)
        v = ((p - p.mean(0)) ** 2).mean(0)
        pix_var[name] = (w * v).mean(-1)
        share = float((w * v).mean())
        var_sum += share
        rows[name] = {"relmse": share, "share": share / total, "mean": float(p.mean() / m.mean())}
    bias = float((w * (m - ref) ** 2).mean())
    rows["covariance"] = {"relmse": total - var_sum - bias, "share": (total - var_sum - bias) / total}
    rows["bias+mean"] = {"relmse": bias, "share": bias / total}
    # Heavy tail: per-pixel error over the seeds, top 0.1 % of pixels.
    e = (w * (x - ref) ** 2).mean(-1).mean(0)
    n_top = max(1, int(e.size * 0.001))
    top = np.argsort(e.ravel())[::-1][:n_top]
    names = list(pix_var)
    stack = np.stack([pix_var[n].ravel() for n in names])
    owner = {}
    for p in top:
        o = names[int(np.argmax(stack[:, p]))]
        owner[o] = owner.get(o, 0) + 1
    tail = {"pixels": n_top, "share": float(e.ravel()[top].sum() / e.sum()), "owner": owner,
            "rows": sorted({int(p // W) for p in top})}
    # Bottom rows (floor meets mirror): which part carries their variance.
    bottom = {n: float(pix_var[n][-6:].sum() / max(1e-300, e[-6:].sum())) for n in names}
    return total, rows, tail, bottom


def analyze(a):
    ref = read_layers(os.path.join(ROOT, REFS[a.alpha][1]))["<root>"]
    imgs, techs, clss = [], {}, {}
    for k in range(1, a.seeds + 1):
        img, tech, cls = components(read_layers(os.path.join(out_dir(a), "seed%d.exr" % k)))
        imgs.append(img)
        for d, src in ((techs, tech), (clss, cls)):
            for n, v in src.items():
                d.setdefault(n, []).append(v)
    res = {"alpha": a.alpha, "spp": a.spp, "seeds": a.seeds, "integrator": a.integrator}
    half = a.seeds // 2
    for fam, parts in (("technique", techs), ("class", clss)):
        total, rows, tail, bottom = shares(imgs, parts, ref)
        halves = [shares(imgs[s], {n: v[s] for n, v in parts.items()}, ref)[1]
                  for s in (slice(0, half), slice(half, None))]
        for n in rows:
            rows[n]["share_halves"] = [h[n]["share"] for h in halves]
        res[fam] = {"relmse": total, "rows": rows, "top0.1%": tail, "bottom6rows": bottom}
    res["relmse_per_image"] = [float(((x - ref) ** 2 / (ref * ref + EPS)).mean()) for x in imgs]
    res["relmse_median_image"] = float(np.median(res["relmse_per_image"]))
    print_tables(res)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)


def print_tables(res):
    print("%s alpha=%s spp=%d K=%d  relMSE of the K images %.4g (median image %.4g; per image: %s)"
          % (res["integrator"], res["alpha"], res["spp"], res["seeds"], res["technique"]["relmse"],
             res["relmse_median_image"], ", ".join("%.3g" % r for r in res["relmse_per_image"])))
    for fam in ("technique", "class"):
        f = res[fam]
        print("\n| %s | share of relMSE | halves | mean contribution |" % fam)
        print("|---|---:|---:|---:|")
        rows = sorted(f["rows"].items(), key=lambda kv: -abs(kv[1]["share"]))
        for n, r in rows:
            if abs(r["share"]) < 1e-4 and n not in ("covariance", "bias+mean"):
                continue
            hv = "/".join("%.1f" % (100 * h) for h in r.get("share_halves", []))
            mean = "%.4f" % r["mean"] if "mean" in r else ""
            print("| %s | %.1f %% | %s | %s |" % (n, 100 * r["share"], hv, mean))
        t = f["top0.1%"]
        print("top 0.1 %% (%d px): %.1f %% of relMSE; rows %s; largest-variance part: %s" % (
            t["pixels"], 100 * t["share"], t["rows"][:12], t["owner"]))
        b = sorted(f["bottom6rows"].items(), key=lambda kv: -kv[1])[:4]
        print("bottom 6 rows, variance share by part: %s" % ", ".join(
            "%s %.1f %%" % (n, 100 * v) for n, v in b))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("render", "analyze"):
        s = sub.add_parser(name)
        s.add_argument("--alpha", choices=sorted(REFS), required=True)
        s.add_argument("--spp", type=int, required=True)
        s.add_argument("--seeds", type=int, default=8)
        s.add_argument("--integrator", default="bslc")
        s.add_argument("--depth", type=int, default=5)
        s.add_argument("--prefix", default="", help="decompose_prefix, e.g. EG")
        s.add_argument("--heuristic", default="balance", choices=["balance", "power"])
        s.add_argument("--extra", default="")
        s.add_argument("--json")
    a = ap.parse_args()
    if a.seeds < 2:
        sys.exit("--seeds must be at least 2")
    render(a) if a.cmd == "render" else analyze(a)


if __name__ == "__main__":
    main()
