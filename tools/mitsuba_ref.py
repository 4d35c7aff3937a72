#!/usr/bin/env python3
"""Render a Mitsuba 3 XML scene with Mitsuba 3 and with bslc at the same settings, compare them,
make the small reference EXRs of refs/, and run the equal-time benchmark.

Requirements: `pip install mitsuba==3.9.1` (scalar_rgb needs nothing else). The llvm_ad_rgb variant
needs libLLVM 19 (`apt-get install libllvm19`); this script sets DRJIT_LIBLLVM_PATH to
/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 when that file exists and the variable is unset.
bslc runs in-process through the `bslc` Python package when it imports (pip install ./crates/python;
$BSLC_BACKEND=cli forces the binary); the binary is taken from $BSLC, else target dirs
($CARGO_TARGET_DIR, target/) are searched.

Settings are matched as follows: the resolution is overridden on both sides (Mitsuba: the film's
`size` parameter through `mi.traverse`; bslc: `--res WxH`), the sample count is passed to
`mi.render(spp=...)` and bslc's `--spp`, and every `-D name=value` goes to `mi.load_file(name=value)`
and to bslc's `-D` (so `max_depth` is matched when the scene reads `$max_depth`; `--max-depth`
overrides it on both sides through the integrator). Seeds are independent between the renderers.

Subcommands

  compare SCENE [--res WxH] [--spp N] [-D k=v ...] [--variant V] [--threads T]
      Renders both, prints each image's mean, the mean relative difference, relMSE of bslc against
      Mitsuba (relMSE = mean over pixels and channels of (x - ref)^2 / (ref^2 + 0.01)) and a per-pixel
      Z-test (bslc's variance of the mean from `--variance`, Mitsuba's from --runs independent renders).

  ref NAME SCENE --res WxH --spp N --runs K [-D k=v ...] [--variant V]
      Writes refs/NAME.exr: K independent Mitsuba renders (seeds 0..K-1, N spp each) averaged, channels
      R,G,B = mean of the K renders and variance.R/G/B = the sample variance of the K renders / K
      (the variance of that mean). The settings are recorded in refs/refs.json, which the Rust test
      crates/core/tests/mitsuba_refs.rs reads its render settings from.

  refs-all [--only NAME,...]
      Regenerates every reference listed in REFS below (the committed refs/ were made by this).

  check NAME[,NAME...] [--spp N]
      Renders bslc at the settings of refs/NAME.exr and prints mean difference, relMSE and the
      Z-test pass fraction against it (what the Rust test asserts, without rebuilding tests).

  bench SCENE --time S [--threads 2] [--ref REF.exr] [--res WxH]
      Equal-time run: bslc `path` for S seconds (bslc's --time), Mitsuba scalar_rgb and llvm_ad_rgb
      `path` rendering successive independent chunks until S seconds have passed (the first chunk's
      JIT compilation is excluded by a warm-up render), each averaged; prints relMSE against REF.
      `--make-ref OUT.exr --spp N` writes a long llvm_ad_rgb reference instead.

Regenerating the committed references: `python3 tools/mitsuba_ref.py refs-all` (about 10 minutes
on 2 cores), then `cargo test -p bslc-core --test mitsuba_refs`.
"""

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LLVM19 = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
if "DRJIT_LIBLLVM_PATH" not in os.environ and os.path.exists(LLVM19):
    os.environ["DRJIT_LIBLLVM_PATH"] = LLVM19

import numpy as np  # noqa: E402

# name: (scene relative to the repo root, width, height, spp per run, runs, defines)
# Resolutions are small so that each EXR stays under ~50 KB; box-filtered scenes give independent
# pixels, other filters are kept as the scene has them (both renderers use the same filter).
# Keep the scene's aspect ratio, or pass its own resolution parameters (-D resx=...): Mitsuba turns
# `fov` into an x-fov with the aspect ratio of the file's film at load time, so overriding the
# film size afterwards (what --res does on the Mitsuba side) changes the view for fov_axis other
# than x when the aspect ratio changes.
REFS = {
    "cbox": ("scenes/mitsuba3-cbox/cbox.xml", 32, 32, 256, 16, {"max_depth": "6"}),
    "cbox_caustic": ("scenes/mitsuba3-tutorials-cbox-caustic/cbox.xml", 32, 32, 512, 16, {}),
    "bitterli_cbox": ("scenes/bitterli-cornell-box/scene_v3.xml", 32, 32, 256, 16, {}),
    "veach_mis_mitsuba": ("scenes/mitsuba3-veach-mis/scene.xml", 48, 32, 256, 16, {}),
    "veach_mis_bitterli": ("scenes/bitterli-veach-mis/scene_v3.xml", 48, 27, 256, 16, {}),
    "veach_ajar": ("scenes/bitterli-veach-ajar/scene_v3.xml", 32, 18, 1024, 16, {}),
    "sdg_mirror_caustic": ("scenes/sdg-mirror-caustic/scene.xml", 32, 32, 1024, 16,
                           {"mirror_alpha": "0.01", "resx": "32", "resy": "32"}),
    # The same image with 32x the samples: its path-traced caustic (seen in the mirror) is
    # heavy-tailed, and at 16 x 1024 spp typical pixels sit below the mean with underestimated
    # variance, so only a low-variance estimator (bslc) notices; this one is tight enough for it.
    "sdg_mirror_caustic_hq": ("scenes/sdg-mirror-caustic/scene.xml", 32, 32, 32768, 16,
                              {"mirror_alpha": "0.01", "resx": "32", "resy": "32"}),
    # The renderer's target roughness (issue: independent proof at alpha = 1e-3 and 1e-4): 48x36
    # keeps the scene's 4:3 aspect; 16 x 65536 spp each (about 5-10 minutes on 2 cores).
    "sdg_a1e3": ("scenes/sdg-mirror-caustic/scene.xml", 48, 36, 65536, 16,
                 {"mirror_alpha": "0.001", "resx": "48", "resy": "36"}),
    "sdg_a1e4": ("scenes/sdg-mirror-caustic/scene.xml", 48, 36, 65536, 16,
                 {"mirror_alpha": "0.0001", "resx": "48", "resy": "36"}),
    "infinite_mirrors": ("scenes/mitsuba3-data-tests/tests/scenes/infinite_mirrors/scene_path.xml",
                         32, 32, 256, 16, {}),
    "directional_direct": ("scenes/mitsuba3-data-tests/tests/scenes/floating_sphere/"
                           "test_directional_direct.xml", 32, 32, 256, 16, {}),
    "roughdielectric": ("scenes/mitsuba3-data-tests/tests/scenes/bsdf_spheres/"
                        "test_roughdielectric_path.xml", 32, 32, 256, 16, {}),
    "roughplastic_linear": ("scenes/mitsuba3-data-tests/tests/scenes/bsdf_spheres/"
                            "test_roughplastic_linear_path.xml", 32, 32, 256, 16, {}),
    "roughplastic_nonlinear": ("scenes/mitsuba3-data-tests/tests/scenes/bsdf_spheres/"
                               "test_roughplastic_nonlinear_path.xml", 32, 32, 256, 16, {}),
    "envmap": ("scenes/test/bsdf_spheres/test_envmap_path.xml",
               32, 32, 256, 16, {}),
    "constant": ("scenes/test/bsdf_spheres/test_constant_path.xml",
                 32, 32, 128, 16, {}),
    "pointlight": ("scenes/test/bsdf_spheres/test_pointlight_path.xml",
                   32, 32, 128, 16, {}),
    "arealight": ("scenes/test/bsdf_spheres/test_arealight_path.xml",
                  32, 32, 256, 16, {}),
    "spot_direct": ("scenes/test/spot_light/test_spot_direct.xml",
                    32, 32, 128, 16, {}),
    "matpreview": ("scenes/mitsuba3-matpreview/matpreview.xml", 32, 24, 256, 16,
                   {"width": "32", "height": "24"}),
}


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def find_bslc():
    if os.environ.get("BSLC"):
        return os.environ["BSLC"]
    dirs = [os.environ.get("CARGO_TARGET_DIR", ""), os.path.join(ROOT, "target")]
    for d in dirs:
        for prof in ("release", "debug"):
            p = os.path.join(d, prof, "bslc")
            if d and os.path.exists(p):
                return p
    sys.exit("bslc binary not found: set $BSLC or build it (cargo build -p bslc)")


def mi_setup(variant, threads):
    import drjit as dr
    import mitsuba as mi
    mi.set_variant(variant)
    dr.set_thread_count(threads)
    mi.set_log_level(mi.LogLevel.Warn)
    return mi


def mi_load(mi, scene, res, defines, max_depth=None):
    """Loads a scene with -D parameters and overrides the film size (and the max depth)."""
    kw = {k: v for k, v in defines.items()}
    s = mi.load_file(os.path.join(ROOT, scene) if not os.path.isabs(scene) else scene, **kw)
    if res is not None:
        p = mi.traverse(s)
        keys = [k for k in p.keys() if k.endswith("film.size")]
        if not keys:
            sys.exit("cannot override the film size of " + scene)
        p[keys[0]] = [res[0], res[1]]
        p.update()
    integ = None
    if max_depth is not None:
        integ = mi.load_dict({"type": "path", "max_depth": int(max_depth)})
    return s, integ


def mi_render(mi, s, integ, spp, seed):
    img = mi.render(s, integrator=integ, spp=spp, seed=seed) if integ is not None \
        else mi.render(s, spp=spp, seed=seed)
    return np.array(img, dtype=np.float64)[:, :, :3]


def mi_runs(variant, scene, res, spp, runs, defines, threads, max_depth=None):
    """K independent renders: (mean, variance of the mean)."""
    mi = mi_setup(variant, threads)
    s, integ = mi_load(mi, scene, res, defines, max_depth)
    imgs = []
    t0 = time.time()
    for k in range(runs):
        imgs.append(mi_render(mi, s, integ, spp, k))
        if runs > 4:
            log(f"  run {k + 1}/{runs} done ({time.time() - t0:.0f} s)")
    a = np.stack(imgs)
    mean = a.mean(axis=0)
    var = a.var(axis=0, ddof=1) / runs if runs > 1 else np.zeros_like(mean)
    return mean, var


def read_exr(path):
    """Reads an EXR as a dict of channel name -> (H, W) array, using OpenEXR through Mitsuba."""
    import mitsuba as mi
    if not mi.variant():
        mi.set_variant("scalar_rgb")
    b = mi.Bitmap(path)
    arr = np.array(b, dtype=np.float64)
    names = [b.struct_()[i].name for i in range(b.channel_count())]
    return {n: arr[:, :, i] for i, n in enumerate(names)}


def bslc_package():
    """The `bslc` Python package (crates/python) if it imports and $BSLC_BACKEND is not `cli`."""
    if os.environ.get("BSLC_BACKEND", "auto") == "cli":
        return None
    try:
        import bslc
    except ImportError:
        return None
    return bslc


def bslc_render(scene, res, spp, defines, threads, seed=1, max_depth=None, time_s=None,
                integrator=None):
    """Runs bslc; returns (mean, variance of the mean or None, seconds). In-process through the
    Python package when it imports (same image as the binary, no EXR round-trip or stderr
    parsing), else with the binary ($BSLC_BACKEND=cli forces the binary)."""
    pkg = bslc_package()
    if pkg is not None:
        t0 = time.time()
        c0 = resource.getrusage(resource.RUSAGE_SELF)
        s = pkg.load(os.path.join(ROOT, scene), params=dict(defines), resolution=res)
        # integrator=None keeps the scene's own integrator settings, as for Mitsuba.
        r = s.render(integrator=integrator, spp=None if time_s is not None else spp,
                     time=time_s, seed=seed, threads=threads, max_depth=max_depth,
                     variance=True, progress=False)
        dt = time.time() - t0
        c1 = resource.getrusage(resource.RUSAGE_SELF)
        bslc_render.last_cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
        bslc_render.last_spp = r.stats["spp"]
        return r.image.astype(np.float64), r.variance.astype(np.float64), dt
    exe = find_bslc()
    with tempfile.TemporaryDirectory() as td:
        out = os.path.join(td, "out.exr")
        # No --integrator by default: the scene's own integrator settings (a `direct` or `moment`
        # node, its max_depth and hide_emitters) apply, as they do for Mitsuba.
        cmd = [exe, "render", os.path.join(ROOT, scene), "-o", out, "--quiet",
               "--threads", str(threads), "--seed", str(seed), "--variance"]
        if integrator:
            cmd += ["--integrator", integrator]
        if res is not None:
            cmd += ["--res", f"{res[0]}x{res[1]}"]
        if time_s is not None:
            cmd += ["--time", str(time_s)]
        elif spp is not None:
            cmd += ["--spp", str(spp)]
        if max_depth is not None:
            cmd += ["--max-depth", str(max_depth)]
        for k, v in defines.items():
            cmd += ["-D", f"{k}={v}"]
        if time_s is not None:
            cmd.remove("--quiet")  # its summary line reports the samples reached
        t0 = time.time()
        c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        r = subprocess.run(cmd, check=True, stderr=subprocess.PIPE, text=True)
        dt = time.time() - t0
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        bslc_render.last_cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
        m = re.search(r"rendered (\d+) spp", r.stderr)
        bslc_render.last_spp = int(m.group(1)) if m else None
        ch = read_exr(out)
    mean = np.stack([ch["R"], ch["G"], ch["B"]], axis=2)
    var = None
    if "variance.R" in ch:
        var = np.stack([ch["variance.R"], ch["variance.G"], ch["variance.B"]], axis=2)
    return mean, var, dt


def rel_mse(x, ref):
    return float(np.mean((x - ref) ** 2 / (ref ** 2 + 0.01)))


def z_test(a, va, b, vb, alpha=0.01):
    """Per-value two-sided Z-test with a Sidak-corrected level; returns the pass fraction."""
    from math import erfc, sqrt
    v = va + vb
    n = a.size
    level = 1.0 - (1.0 - alpha) ** (1.0 / n)
    d = (a - b).ravel()
    v = v.ravel()
    ok = 0
    for di, vi in zip(d, v):
        if vi > 0:
            p = erfc(abs(di) / sqrt(2 * vi))
            ok += p > level
        else:
            ok += abs(di) <= 1e-5 * max(abs(di), 1e-6)
    return ok / n


def parse_defines(ds):
    out = {}
    for d in ds or []:
        k, _, v = d.partition("=")
        out[k] = v
    return out


def parse_res(r):
    if r is None:
        return None
    w, _, h = r.lower().partition("x")
    return (int(w), int(h))


def cmd_compare(a):
    res = parse_res(a.res)
    defines = parse_defines(a.D)
    t0 = time.time()
    m_mean, m_var = mi_runs(a.variant, a.scene, res, max(1, a.spp // a.runs), a.runs, defines,
                            a.threads, a.max_depth)
    tm = time.time() - t0
    b_mean, b_var, tb = bslc_render(a.scene, res, a.spp, defines, a.threads,
                                    max_depth=a.max_depth, integrator=a.integrator)
    mm, bm = m_mean.mean(), b_mean.mean()
    print(f"scene {a.scene} res {res} spp {a.spp} defines {defines}")
    print(f"mitsuba {a.variant}: mean {mm:.6f} (R {m_mean[..., 0].mean():.5f} "
          f"G {m_mean[..., 1].mean():.5f} B {m_mean[..., 2].mean():.5f}) {tm:.1f} s")
    print(f"bslc {a.integrator or 'scene'}: mean {bm:.6f} (R {b_mean[..., 0].mean():.5f} "
          f"G {b_mean[..., 1].mean():.5f} B {b_mean[..., 2].mean():.5f}) {tb:.1f} s")
    print(f"mean rel diff (bslc/mitsuba - 1): {bm / mm - 1:+.4%}")
    print(f"relMSE(bslc vs mitsuba): {rel_mse(b_mean, m_mean):.5f}")
    if b_var is not None:
        print(f"z-test pass fraction (alpha 0.01 Sidak): {z_test(b_mean, b_var, m_mean, m_var):.4f}")
    if a.save:
        np.savez(a.save, mitsuba=m_mean, mitsuba_var=m_var, bslc=b_mean, bslc_var=b_var)


def write_ref(path, mean, var):
    import mitsuba as mi
    data = np.concatenate([mean, var], axis=2).astype(np.float32)
    b = mi.Bitmap(data, pixel_format=mi.Bitmap.PixelFormat.MultiChannel,
                  channel_names=["R", "G", "B", "variance.R", "variance.G", "variance.B"])
    b.write(path)


def make_ref(name, variant, threads):
    scene, w, h, spp, runs, defines = REFS[name]
    t0 = time.time()
    mean, var = mi_runs(variant, scene, (w, h), spp, runs, defines, threads)
    out = os.path.join(ROOT, "refs", name + ".exr")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    write_ref(out, mean, var)
    dt = time.time() - t0
    log(f"{name}: {w}x{h}, {runs} x {spp} spp, mean {mean.mean():.5f}, "
        f"{os.path.getsize(out)} bytes, {dt:.1f} s")
    return {"scene": scene, "width": w, "height": h, "spp_per_run": spp, "runs": runs,
            "defines": defines, "variant": variant, "mean": float(mean.mean()),
            "mitsuba": "3.9.1"}


def cmd_ref(a):
    if a.name not in REFS:
        REFS[a.name] = (a.scene, *parse_res(a.res), a.spp, a.runs, parse_defines(a.D))
    update_index({a.name: make_ref(a.name, a.variant, a.threads)})


def update_index(entries):
    idx_path = os.path.join(ROOT, "refs", "refs.json")
    idx = {}
    if os.path.exists(idx_path):
        with open(idx_path) as f:
            idx = json.load(f)
    idx.update(entries)
    with open(idx_path, "w") as f:
        json.dump(dict(sorted(idx.items())), f, indent=1)
        f.write("\n")


def cmd_refs_all(a):
    names = a.only.split(",") if a.only else list(REFS)
    entries = {}
    for n in names:
        try:
            entries[n] = make_ref(n, a.variant, a.threads)
        except Exception as e:  # one broken scene must not stop the others
            log(f"{n}: FAILED: {e}")
    update_index(entries)


def cmd_check(a):
    for name in a.names.split(","):
        scene, w, h, spp, runs, defines = REFS[name]
        ch = read_exr(os.path.join(ROOT, "refs", name + ".exr"))
        ref = np.stack([ch["R"], ch["G"], ch["B"]], axis=2)
        rvar = np.stack([ch["variance.R"], ch["variance.G"], ch["variance.B"]], axis=2)
        b, bvar, tb = bslc_render(scene, (w, h), a.spp, defines, a.threads,
                                  integrator=a.integrator)
        print(f"{name}: bslc {b.mean():.5f} (R {b[..., 0].mean():.4f} G {b[..., 1].mean():.4f} "
              f"B {b[..., 2].mean():.4f}) mitsuba {ref.mean():.5f} (R {ref[..., 0].mean():.4f} "
              f"G {ref[..., 1].mean():.4f} B {ref[..., 2].mean():.4f}) diff "
              f"{b.mean() / ref.mean() - 1:+.3%} relMSE {rel_mse(b, ref):.5f} "
              f"(SE {np.sqrt((bvar + rvar).sum()) / b.size / ref.mean():.3%}) "
              f"z-pass {z_test(b, bvar, ref, rvar):.4f} ({tb:.1f} s)", flush=True)


def mi_equal_time(variant, scene, res, defines, threads, seconds, chunk):
    mi = mi_setup(variant, threads)
    s, integ = mi_load(mi, scene, res, defines)
    mi_render(mi, s, integ, 1, 10_000)  # warm-up (kernel compilation for llvm)
    acc, n, spp = None, 0, 0
    t0 = time.time()
    c0 = time.process_time()  # all threads of this process
    while time.time() - t0 < seconds:
        img = mi_render(mi, s, integ, chunk, n)
        acc = img if acc is None else acc + img
        n += 1
        spp += chunk
    return acc / n, spp, time.time() - t0, time.process_time() - c0


def cmd_bench(a):
    res = parse_res(a.res)
    defines = parse_defines(a.D)
    if a.make_ref:
        t0 = time.time()
        mean, var = mi_runs("llvm_ad_rgb", a.scene, res, a.spp // a.runs, a.runs, defines,
                            a.threads)
        write_ref(a.make_ref, mean, var)
        log(f"reference {a.make_ref}: {a.spp} spp, mean {mean.mean():.6f}, "
            f"{time.time() - t0:.0f} s")
        return
    ch = read_exr(a.ref)
    ref = np.stack([ch["R"], ch["G"], ch["B"]], axis=2)
    rows = []
    b, _, tb = bslc_render(a.scene, res, None, defines, a.threads, time_s=a.time,
                           integrator=a.integrator, seed=7)
    rows.append((f"bslc {a.integrator or 'path'}", rel_mse(b, ref), b.mean(), tb,
                 bslc_render.last_spp, bslc_render.last_cpu))
    # Subprocesses: one Mitsuba variant per process (variants cannot be switched reliably).
    for variant in ("scalar_rgb", "llvm_ad_rgb"):
        r = subprocess.run([sys.executable, __file__, "_mi_time", a.scene, "--variant", variant,
                            "--time", str(a.time), "--threads", str(a.threads),
                            "--res", a.res or "", "--chunk", str(a.chunk)]
                           + sum([["-D", d] for d in a.D or []], []),
                           check=True, capture_output=True, text=True)
        out = json.loads(r.stdout.strip().splitlines()[-1])
        img = np.load(out["npy"])
        rows.append((f"mitsuba {variant} path", rel_mse(img, ref), img.mean(), out["secs"],
                     out["spp"], out["cpu"]))
    print(f"reference mean {ref.mean():.6f}")
    # On a shared machine wall-clock shares vary: also report CPU seconds and the work-normalised
    # efficiency 1 / (relMSE x CPU seconds) (relMSE of an unbiased estimator ~ 1 / work).
    print("| renderer | relMSE | mean | wall s | CPU s | spp | 1/(relMSE*CPU s) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]:.4f} | {r[2]:.5f} | {r[3]:.1f} | {r[5]:.1f} | {r[4]} | "
              f"{1.0 / (r[1] * r[5]):.2f} |")


def cmd_mi_time(a):
    res = parse_res(a.res) if a.res else None
    img, spp, secs, cpu = mi_equal_time(a.variant, a.scene, res, parse_defines(a.D),
                                        a.threads, a.time, a.chunk)
    fd, npy = tempfile.mkstemp(suffix=".npy")
    os.close(fd)
    np.save(npy, img)
    print(json.dumps({"npy": npy, "spp": spp, "secs": secs, "cpu": cpu}))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)

    def command(name, f, *positional, shared=True, **options):
        """Subcommand `name`, run by `f`: its positional arguments, then (if `shared`) the scene
        and the options every scene command takes, then `options` as flag=(type, default)."""
        q = sub.add_parser(name)
        for arg in positional:
            q.add_argument(arg)
        if shared:
            q.add_argument("scene")
            q.add_argument("--res")
            q.add_argument("-D", action="append")
            q.add_argument("--variant", default="scalar_rgb")
            q.add_argument("--threads", type=int, default=2)
        for key, (kind, default) in options.items():
            q.add_argument("--" + key.replace("_", "-"), type=kind, default=default)
        q.set_defaults(f=f)

    command("compare", cmd_compare, spp=(int, 64), runs=(int, 8), max_depth=(int, None),
            integrator=(str, None), save=(str, None))
    command("ref", cmd_ref, "name", spp=(int, 256), runs=(int, 16))
    command("refs-all", cmd_refs_all, shared=False, only=(str, None),
            variant=(str, "scalar_rgb"), threads=(int, 2))
    command("check", cmd_check, "names", shared=False, spp=(int, 256), threads=(int, 2),
            integrator=(str, None))
    command("bench", cmd_bench, time=(float, 20.0), ref=(str, None), make_ref=(str, None),
            spp=(int, 65536), runs=(int, 16), chunk=(int, 4), integrator=(str, None))
    command("_mi_time", cmd_mi_time, time=(float, 20.0), chunk=(int, 4))

    a = p.parse_args()
    a.f(a)


if __name__ == "__main__":
    main()
