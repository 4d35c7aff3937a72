#!/usr/bin/env python3
"""Equal-time comparison harness: scenes x methods x time budgets (x seeds) -> results.json + report.

Methods (a config's "methods" list; strings "kind:name" or objects with id/kind/integrator/...):
  bslc:<integrator>     `bslc render SCENE --integrator NAME --time T --res WxH -D k=v --seed S`
                        (names that the binary does not know are skipped with a note, so configs
                        can list integrators that are still being written: path, bdpt, lvcbpt, bslc);
                        run in-process through the Python package when `import bslc` works
                        (crates/python; same images, no subprocess or EXR metadata round-trip),
                        else with the binary (`--backend cli` forces the binary)
  mitsuba:<integrator>  Mitsuba 3 (path, ptracer, ...) via peer_mitsuba.py, if `mitsuba` imports
  luxcore:<engine>      LuxCore (PATHCPU, BIDIRCPU, BIDIRVMCPU, ...) via peer_luxcore.py + the mi2lux
                        converter, if `pyluxcore` imports; a BIDIRVMCPU method object may carry
                        "bidirvm": {"radius_factor", "radius_alpha", "light_paths"} (its start
                        radius scale, alpha and light paths per pass, e.g. matched to bslc's vcm)
Budget semantics: a budget T is the wall time of the whole run including preprocessing (scene load,
BVH build, Mitsuba's JIT). bslc is given `--time T - setup`, where setup is measured once per
scene by a 1-spp probe (wall time minus the EXR's `render_time`); every run records its wall time,
render time and setup, and the plots use the measured wall time.

Errors: `bslc compare REF IMG... --json` (relMSE, robust relMSE, mean ratios, false-colour maps).
Reference: per scene, a long run of a chosen method (config "reference"), cached next to the
results with the settings it was made with, or an existing file ("file"). A "check" entry
({"method": ..., "time": ..., "seed": ...}) renders a second, independent long run (best: another
estimator) and records `bslc compare --ztest` of it against the reference (per-pixel and 8x8-block
Z-tests, mean difference in standard errors): the evidence that the reference can be trusted.
bslc methods may carry extra command-line arguments ("args": ["--cull-c", "4"]).

Usage:
  python3 tools/eqtime/eqtime.py --preset talk          # the talk figures (a few minutes)
  python3 tools/eqtime/eqtime.py --preset smoke --out /tmp/x   # tiny, seconds (browser test)
  python3 tools/eqtime/eqtime.py --config my.json
  python3 tools/eqtime/eqtime.py --preset talk --report-only   # rebuild the HTML from results.json
"""
import argparse
import hashlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
import report  # noqa: E402


def log(*a):
    print("[eqtime]", *a, file=sys.stderr, flush=True)


def load_config(args):
    path = args.config or os.path.join(HERE, "presets", args.preset + ".json")
    with open(path) as f:
        cfg = json.load(f)
    if args.budgets:
        cfg["budgets"] = [float(b) for b in args.budgets.split(",")]
    if args.seeds:
        cfg["seeds"] = [int(s) for s in args.seeds.split(",")]
    if args.methods:
        cfg["methods"] = args.methods.split(",")
    if args.scenes:
        keep = set(args.scenes.split(","))
        cfg["scenes"] = [s for s in cfg["scenes"] if s["id"] in keep]
    if args.ref_time:
        for s in cfg["scenes"]:
            s.setdefault("reference", {})["time"] = args.ref_time
    if args.name:
        cfg["name"] = args.name
    return cfg


def method_spec(m):
    """Normalises a method entry to a dict with id, kind, integrator (+ optional overrides)."""
    if isinstance(m, str):
        kind, _, name = m.partition(":")
        m = {"kind": kind, "integrator": name}
    m = dict(m)
    m.setdefault("id", "%s-%s" % (m["kind"], m["integrator"].lower()))
    m.setdefault("label", "%s %s" % (m["kind"], m["integrator"]))
    return m


def scene_path(s):
    p = s["file"]
    return p if os.path.isabs(p) else os.path.join(ROOT, p)


def has_module(name):
    return importlib.util.find_spec(name) is not None


# ---------------------------------------------------------------- bslc


class Bslc:
    def __init__(self, exe, threads):
        self.exe = exe
        self.threads = threads
        self.known = {}

    def cmd(self, s, integrator, out, seed, time_s=None, spp=None, max_depth=None, args=(),
            variance=False):
        c = [self.exe, "render", scene_path(s), "--integrator", integrator, "-o", out,
             "--seed", str(seed), "--quiet"] + list(args)
        if variance:
            c.append("--variance")
        if "res" in s:
            c += ["--res", "%dx%d" % tuple(s["res"])]
        for k, v in s.get("params", {}).items():
            c += ["-D", "%s=%s" % (k, v)]
        if self.threads:
            c += ["--threads", str(self.threads)]
        if time_s is not None:
            c += ["--time", "%.3f" % time_s]
        if spp is not None:
            c += ["--spp", str(spp)]
        md = max_depth if max_depth is not None else s.get("max_depth")
        if md is not None:
            c += ["--max-depth", str(md)]
        return c

    def run(self, cmd, out):
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            return {"ok": False, "error": (p.stderr or p.stdout).strip()[-2000:]}
        meta = exr_meta(self.exe, out)
        rt = float(meta.get("render_time", "nan"))
        return {"ok": True, "wall": wall, "render_time": rt, "setup": wall - rt,
                "spp": int(meta.get("spp", "0")), "renderer": meta.get("renderer", "bslc"),
                "command": " ".join(cmd)}

    def probe(self, s, m, tmp):
        """1-spp run: is the integrator known, and how long is setup (load + BVH) here?"""
        key = (s["id"], m["integrator"], m.get("max_depth"), tuple(m.get("args", ())))
        if key not in self.known:
            out = os.path.join(tmp, "probe-%s-%s.exr" % (s["id"], m["id"]))
            r = self.run(self.cmd(s, m["integrator"], out, 0, spp=1,
                                  max_depth=m.get("max_depth"), args=m.get("args", ())), out)
            self.known[key] = r
        return self.known[key]

    def render(self, s, m, budget, seed, out, tmp, variance=False):
        pr = self.probe(s, m, tmp)
        if not pr["ok"]:
            return pr
        setup = max(pr["setup"], 0.0)
        t = max(budget - setup, 0.05)
        return self.run(self.cmd(s, m["integrator"], out, seed, time_s=t,
                                 max_depth=m.get("max_depth"), args=m.get("args", ()),
                                 variance=variance), out)


class BslcPy(Bslc):
    """bslc runs through the Python package (`import bslc`, crates/python) instead of the binary:
    the scene is loaded once per scene and parameter set (its load time is the run's setup,
    as the binary's probe measures it), every run renders in this process and writes its EXR
    with `bslc.write`, and spp and render time come back as numbers, with no EXR metadata
    round-trip through `bslc compare`. Same images as the binary (bit-identical for the same
    spp and seed). Methods whose extra arguments are not culling options run with the binary."""

    OPTIONS = {"--cull-c": ("c", float), "--alpha-max": ("alpha_max", float),
               "--cull-rng": ("rng", str), "--technique": ("technique", str)}

    def __init__(self, exe, threads):
        super().__init__(exe, threads)
        import bslc
        self.bslc = bslc
        self.scenes = {}

    def options(self, args):
        """The render() options of a method's extra CLI arguments, or None if any is unknown."""
        out, args = {}, list(args)
        while args:
            a = args.pop(0)
            if a == "--no-culling":
                out["culling"] = False
            elif a == "--cull-isotropic":
                out["anisotropic"] = False
            elif a in self.OPTIONS and args:
                name, conv = self.OPTIONS[a]
                out[name] = conv(args.pop(0))
            else:
                return None
        return out

    def scene(self, s):
        key = (s["id"], json.dumps(s.get("params", {}), sort_keys=True), tuple(s.get("res", ())))
        if key not in self.scenes:
            t0 = time.perf_counter()
            sc = self.bslc.load(scene_path(s), params={k: str(v) for k, v in
                                                       s.get("params", {}).items()},
                                resolution=tuple(s["res"]) if "res" in s else None)
            self.scenes[key] = (sc, time.perf_counter() - t0)
        return self.scenes[key]

    def run_py(self, s, m, out, seed, time_s=None, spp=None, variance=False):
        opts = self.options(m.get("args", ()))
        try:
            sc, setup = self.scene(s)
            md = m.get("max_depth") if m.get("max_depth") is not None else s.get("max_depth")
            t0 = time.perf_counter()
            r = sc.render(integrator=m["integrator"], spp=spp, time=time_s, seed=seed,
                          threads=self.threads or None, max_depth=md, variance=True,
                          progress=False, **opts)
            if not variance:
                r.variance = None
            self.bslc.write(out, r)
            wall = setup + time.perf_counter() - t0
        except (self.bslc.Error, ValueError, TypeError, OSError) as e:
            return {"ok": False, "error": str(e).strip()[-2000:]}
        return {"ok": True, "wall": wall, "render_time": r.stats["time"], "setup": setup,
                "spp": r.stats["spp"], "renderer": r.metadata.get("renderer", "bslc"),
                "command": "bslc.load(%r).render(integrator=%r, time=%r, spp=%r, seed=%d%s)" % (
                    scene_path(s), m["integrator"], time_s, spp, seed,
                    "".join(", %s=%r" % kv for kv in sorted(opts.items())))}

    def probe(self, s, m, tmp):
        if self.options(m.get("args", ())) is None:
            return super().probe(s, m, tmp)
        key = (s["id"], m["integrator"], m.get("max_depth"), tuple(m.get("args", ())))
        if key not in self.known:
            out = os.path.join(tmp, "probe-%s-%s.exr" % (s["id"], m["id"]))
            self.known[key] = self.run_py(s, m, out, 0, spp=1)
        return self.known[key]

    def render(self, s, m, budget, seed, out, tmp, variance=False):
        if self.options(m.get("args", ())) is None:
            return super().render(s, m, budget, seed, out, tmp, variance)
        pr = self.probe(s, m, tmp)
        if not pr["ok"]:
            return pr
        t = max(budget - max(pr["setup"], 0.0), 0.05)
        return self.run_py(s, m, out, seed, time_s=t, variance=variance)


def make_bslc(exe, threads, backend):
    """The bslc runner: the Python package when it imports (backend "auto") or when asked
    ("python"), else the binary ("cli")."""
    if backend == "python" or (backend == "auto" and has_module("bslc")):
        try:
            runner = BslcPy(exe, threads)
            log("bslc runs through the Python package (--backend cli: the binary)")
            return runner
        except ImportError as e:
            if backend == "python":
                raise SystemExit("--backend python: cannot import bslc (pip install ./crates/python): %s" % e)
    return Bslc(exe, threads)


def exr_meta(exe, path):
    """EXR string metadata via `bslc compare --json` (the image against itself)."""
    p = subprocess.run([exe, "compare", path, path, "--json"], capture_output=True, text=True)
    if p.returncode != 0:
        return {}
    return json.loads(p.stdout)["reference"]["metadata"]


# ---------------------------------------------------------------- peers (own processes)


def run_peer(script, args, timeout):
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, os.path.join(HERE, script), json.dumps(args)],
                           capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"ok": False, "error": "timed out after %.0f s" % timeout}
    outer = time.perf_counter() - t0
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        return {"ok": False, "error": (p.stderr or "no output").strip()[-2000:]}
    r = json.loads(lines[-1])
    r["process_wall"] = outer
    if not r.get("ok"):
        r["error"] = r.get("error", "") + "\n" + p.stderr.strip()[-1500:]
    return r


def peer_render(cfg, s, m, budget, seed, out):
    args = {"scene": scene_path(s), "params": s.get("params", {}), "integrator": m["integrator"],
            "max_depth": m.get("max_depth", s.get("max_depth")), "budget": budget, "seed": seed,
            "threads": cfg.get("threads", 0), "out": out, "res": s.get("res")}
    if m["kind"] == "mitsuba":
        args["variant"] = m.get("variant", cfg.get("mitsuba_variant", "llvm_ad_rgb"))
        r = run_peer("peer_mitsuba.py", args, timeout=budget * 4 + 120)
        if r.get("ok"):
            r["command"] = "peer_mitsuba.py (Mitsuba %s, %s, %s, max_depth %s)" % (
                r.get("renderer", ""), r.get("variant"), m["integrator"], args["max_depth"])
        return r
    if m["kind"] == "luxcore":
        args["engine"] = m["integrator"]
        # BIDIRVMCPU's radius settings (see peer_luxcore.py), e.g. matched to bslc's vcm.
        if m.get("bidirvm"):
            args["bidirvm"] = m["bidirvm"]
        args["workdir"] = os.path.join(os.path.dirname(out), "lux-" + s["id"])
        r = run_peer("peer_luxcore.py", args, timeout=budget * 4 + 120)
        if r.get("ok"):
            r["command"] = "peer_luxcore.py (LuxCore %s, %s via mi2lux, max_depth %s%s)" % (
                r.get("renderer", ""), m["integrator"], args["max_depth"],
                ", bidirvm %s" % json.dumps(m["bidirvm"], sort_keys=True) if m.get("bidirvm") else "")
        return r
    return {"ok": False, "error": "unknown method kind '%s'" % m["kind"]}


def available(m):
    if m["kind"] == "bslc":
        return True, ""
    mod = {"mitsuba": "mitsuba", "luxcore": "pyluxcore"}.get(m["kind"])
    if mod is None:
        return False, "unknown kind"
    if not has_module(mod):
        return False, "%s not installed" % mod
    return True, ""


# ---------------------------------------------------------------- driver


def make_reference(cfg, s, bslc, sdir, tmp):
    ref = dict(cfg.get("reference", {}))
    ref.update(s.get("reference", {}))
    if "file" in ref:
        path = ref["file"] if os.path.isabs(ref["file"]) else os.path.join(ROOT, ref["file"])
        # Only the file: a "check" (or method) of the preset's default reference does not apply
        # to it, and the report would take a "check" here for a check run's result.
        return path, {"how": "existing file %s" % ref["file"], "file": ref["file"]}
    # "method" may be a list: the first one that is available here (e.g. Mitsuba, else bslc).
    choices = ref.get("method", "bslc:path")
    choices = [method_spec(c) for c in (choices if isinstance(choices, list) else [choices])]
    m = next((c for c in choices if available(c)[0]), choices[-1])
    budget = float(ref.get("time", 60))
    seed = int(ref.get("seed", 1000003))
    desc = {"method": m, "time": budget, "seed": seed, "scene": s}
    if "check" in ref:
        desc["check"] = ref["check"]
    key = hashlib.sha1(json.dumps(desc, sort_keys=True).encode()).hexdigest()[:12]
    out = os.path.join(sdir, "reference.exr" if m["kind"] == "bslc" else "reference.pfm")
    side = os.path.join(sdir, "reference.json")
    if os.path.exists(out) and os.path.exists(side):
        with open(side) as f:
            old = json.load(f)
        if old.get("key") == key:
            log("reference for %s: cached (%s)" % (s["id"], old["how"]))
            return out, old
    log("reference for %s: %s for %.0f s" % (s["id"], m["label"], budget))
    if m["kind"] == "bslc":
        r = bslc.render(s, m, budget, seed, out, tmp, variance=True)
    else:
        r = peer_render(cfg, s, m, budget, seed, out)
    if not r.get("ok"):
        raise SystemExit("reference for %s failed: %s" % (s["id"], r.get("error")))
    info = {"key": key, "how": "%s, %.0f s wall, %d spp, seed %d" % (
        m["label"], r["wall"], r["spp"], seed), "run": r}
    if "check" in ref:
        info["check"] = check_reference(s, bslc, sdir, tmp, out, ref["check"])
    with open(side, "w") as f:
        json.dump(info, f, indent=1)
    return out, info


def check_reference(s, bslc, sdir, tmp, ref_out, chk):
    """Renders the independent check run of a reference and Z-tests it against the reference."""
    m = method_spec(chk.get("method", "bslc:bdpt"))
    if m["kind"] != "bslc":
        raise SystemExit("reference check: only bslc methods can be checked (need --variance)")
    budget = float(chk.get("time", 60))
    seed = int(chk.get("seed", 2000003))
    out = os.path.join(sdir, "reference-check.exr")
    log("reference check for %s: %s for %.0f s" % (s["id"], m["label"], budget))
    r = bslc.render(s, m, budget, seed, out, tmp, variance=True)
    if not r.get("ok"):
        raise SystemExit("reference check for %s failed: %s" % (s["id"], r.get("error")))
    return {"how": "%s, %.0f s wall, %d spp, seed %d" % (m["label"], r["wall"], r["spp"], seed),
            "run": r, "ztest": ztest(bslc.exe, ref_out, out, s)}


def ztest(exe, ref, img, s):
    """`bslc compare --ztest` of one image against the reference (whole image and crop)."""
    cmd = [exe, "compare", ref, img, "--json", "--ztest"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit("bslc compare --ztest failed: " + p.stderr)
    r = json.loads(p.stdout)["images"][0]
    return {"ztest": r["ztest"], "mean_ratio": r["mean_ratio"], "rel_mse": r["rel_mse"]}


def compare(exe, ref, images, sdir, s, exposure):
    cmd = [exe, "compare", ref] + images + ["--json", "--error-images",
                                            os.path.join(sdir, "png"), "--previews",
                                            os.path.join(sdir, "png"), "--exposure",
                                            str(exposure)]
    if s.get("crop"):
        cmd += ["--region", ",".join(str(v) for v in s["crop"])]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit("bslc compare failed: " + p.stderr)
    return json.loads(p.stdout)


def score(exe, ref, images, where, sdir, s, srec, odir):
    """Errors of `images` (absolute paths; `where`: their run records, updated) against `ref`."""
    cmp = compare(exe, ref, images, sdir, s, s.get("exposure", 0.0))
    srec["reference"]["preview"] = os.path.relpath(cmp["reference"]["preview"], odir)
    srec["reference"]["mean"] = cmp["reference"]["mean"]
    srec["definitions"] = cmp["definitions"]
    for r, c in zip(where, cmp["images"]):
        for k in ("mse", "rel_mse", "rel_mse_robust", "mean_ratio", "non_finite", "region"):
            r[k] = c[k]
        r["preview"] = os.path.relpath(c["preview"], odir)
        r["error_image"] = os.path.relpath(c["error_image"], odir)
        r["image"] = os.path.relpath(r["image"], odir)


def rescore(cfg, exe, odir, results_path):
    """Scores the images of an existing results.json again against the config's references
    (e.g. a reference file that was made or improved after the runs), keeping the runs."""
    with open(results_path) as f:
        res = json.load(f)
    scenes = {s["id"]: s for s in cfg["scenes"]}
    for srec in res["scenes"]:
        s = scenes.get(srec["id"])
        if s is None:
            log("rescore: %s is not in the config, left as it was" % srec["id"])
            continue
        sdir = os.path.join(odir, s["id"])
        want = dict(cfg.get("reference", {}))
        want.update(s.get("reference", {}))
        if "file" in want:
            ref, ref_info = make_reference(cfg, s, None, sdir, None)
        else:  # a reference run of the harness: the one the runs were scored against
            ref = next((os.path.join(sdir, n) for n in ("reference.exr", "reference.pfm")
                        if os.path.exists(os.path.join(sdir, n))), "")
            ref_info = srec["reference"]
        if not os.path.exists(ref):
            raise SystemExit("rescore: reference %s does not exist" % ref)
        srec["reference"] = ref_info
        where = [r for m in srec["methods"] for r in m["runs"] if r.get("ok", True)
                 and r.get("image")]
        for r in where:
            r["image"] = os.path.join(odir, r["image"])
        if where:
            score(exe, ref, [r["image"] for r in where], where, sdir, s, srec, odir)
    res["rescored"] = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
    with open(results_path, "w") as f:
        json.dump(res, f, indent=1)
    report.write(res, odir)
    log("rescored: " + results_path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="talk")
    ap.add_argument("--config")
    ap.add_argument("--name")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "eqtime"))
    ap.add_argument("--bslc", default=os.environ.get("BSLC"),
                    help="bslc binary (default: $BSLC, else target/release/bslc)")
    ap.add_argument("--backend", choices=("auto", "python", "cli"), default="auto",
                    help="bslc runs: the Python package if it imports (auto), or always the "
                         "binary (cli); `bslc compare` always uses the binary")
    ap.add_argument("--budgets", help="comma-separated seconds, overrides the config")
    ap.add_argument("--seeds")
    ap.add_argument("--methods", help="comma-separated kind:name list, overrides the config")
    ap.add_argument("--scenes", help="comma-separated scene ids to keep")
    ap.add_argument("--ref-time", type=float, help="reference time in seconds (all scenes)")
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--rescore", action="store_true",
                    help="score the images of an existing results.json again against the "
                         "config's references (a reference file made after the runs)")
    ap.add_argument("--merge", action="store_true",
                    help="keep the methods of an existing results.json that this run does not "
                         "redo (e.g. add an integrator that just landed: --methods bslc:bdpt "
                         "--merge); their references must be unchanged")
    a = ap.parse_args()
    cfg = load_config(a)
    name = cfg.get("name", a.preset)
    odir = os.path.join(os.path.abspath(a.out), name)
    os.makedirs(odir, exist_ok=True)
    results_path = os.path.join(odir, "results.json")
    if a.report_only:
        with open(results_path) as f:
            res = json.load(f)
        report.write(res, odir)
        log("report: " + os.path.join(odir, "index.html"))
        return
    exe = a.bslc or os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target")),
                                 "release", "bslc")
    if not os.path.exists(exe):
        raise SystemExit("bslc binary not found at %s (cargo build --release, or --bslc PATH)" % exe)
    exe = os.path.abspath(exe)
    if a.rescore:
        rescore(cfg, exe, odir, results_path)
        return
    bslc = make_bslc(exe, cfg.get("threads", 0), a.backend)
    tmp = os.path.join(odir, "tmp")
    os.makedirs(tmp, exist_ok=True)
    methods = [method_spec(m) for m in cfg["methods"]]
    old_scenes = {}
    if a.merge and os.path.exists(results_path):
        with open(results_path) as f:
            old_res = json.load(f)
        old_scenes = {s["id"]: s for s in old_res["scenes"]}
    res = {"name": name, "config": cfg, "created": time.strftime("%Y-%m-%d %H:%M:%S UTC",
                                                                 time.gmtime()),
           "host": {"cpus": os.cpu_count(), "threads": cfg.get("threads", 0)},
           "scenes": []}
    for s in cfg["scenes"]:
        sdir = os.path.join(odir, s["id"])
        os.makedirs(os.path.join(sdir, "img"), exist_ok=True)
        ref, ref_info = make_reference(cfg, s, bslc, sdir, tmp)
        srec = {"id": s["id"], "title": s.get("title", s["id"]), "file": s["file"],
                "params": s.get("params", {}), "res": s.get("res"), "crop": s.get("crop"),
                "max_depth": s.get("max_depth"), "reference": ref_info, "methods": [],
                "skipped": []}
        images, where = [], []
        for m in methods:
            ok, why = available(m)
            if ok and m["kind"] == "bslc":
                pr = bslc.probe(s, m, tmp)
                ok, why = pr["ok"], "" if pr["ok"] else pr["error"].splitlines()[-1]
            if not ok:
                log("skip %s on %s: %s" % (m["id"], s["id"], why))
                srec["skipped"].append({"id": m["id"], "label": m["label"], "why": why})
                continue
            mrec = {"id": m["id"], "label": m["label"], "kind": m["kind"],
                    "integrator": m["integrator"], "runs": []}
            for budget in cfg["budgets"]:
                for seed in cfg.get("seeds", [0]):
                    ext = "exr" if m["kind"] == "bslc" else "pfm"
                    out = os.path.join(sdir, "img", "%s-t%g-s%d.%s" % (m["id"], budget, seed, ext))
                    if m["kind"] == "bslc":
                        r = bslc.render(s, m, budget, seed, out, tmp)
                    else:
                        r = peer_render(cfg, s, m, budget, seed, out)
                    if not r.get("ok"):
                        log("FAILED %s %s %gs: %s" % (s["id"], m["id"], budget, r.get("error")))
                        mrec["runs"].append({"budget": budget, "seed": seed, "ok": False,
                                             "error": r.get("error")})
                        continue
                    log("%s %-16s %5.2fs budget: %5d spp, wall %.2fs, setup %.2fs" % (
                        s["id"], m["id"], budget, r["spp"], r["wall"], r["setup"]))
                    r.update({"budget": budget, "seed": seed, "image": out})
                    mrec["runs"].append(r)
                    images.append(out)
                    where.append(r)
            srec["methods"].append(mrec)
        if images:
            score(exe, ref, images, where, sdir, s, srec, odir)
        old = old_scenes.pop(s["id"], None)
        if old is not None:
            if old["reference"].get("key") != srec["reference"].get("key"):
                log("merge: reference of %s changed, old rows dropped" % s["id"])
            else:
                redone = {m["id"] for m in srec["methods"]} | {k["id"] for k in srec["skipped"]}
                order = [m["id"] for m in methods]
                kept = [m for m in old["methods"] if m["id"] not in redone]
                srec["methods"] = sorted(kept + srec["methods"], key=lambda m: order.index(
                    m["id"]) if m["id"] in order else -1)
                srec["skipped"] = [k for k in srec["skipped"]
                                   if k["id"] not in {m["id"] for m in kept}]
                srec.setdefault("definitions", old.get("definitions"))
                srec["reference"].setdefault("preview", old["reference"].get("preview"))
                srec["reference"].setdefault("mean", old["reference"].get("mean"))
        res["scenes"].append(srec)
        with open(results_path, "w") as f:
            json.dump(res, f, indent=1)
    res["scenes"] += list(old_scenes.values())  # scenes not redone by a merge run
    with open(results_path, "w") as f:
        json.dump(res, f, indent=1)
    shutil.rmtree(tmp, ignore_errors=True)
    report.write(res, odir)
    log("results: " + results_path)
    log("report: " + os.path.join(odir, "index.html"))


if __name__ == "__main__":
    main()
