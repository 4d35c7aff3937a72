#!/usr/bin/env python3
"""Overhead of the Python call against the CLI for the same render (docs/python.md).

Runs, alternating, `bslc render SCENE ... -o out.exr` (wall time of the process) and a fresh
Python process doing `bslc.load` + `Scene.render` + `bslc.write` with the same arguments (wall
time of the process, and of each step), REPS times each; prints medians and checks that the two
EXRs hold the same pixels.

    python3 crates/python/bench/overhead.py --bslc target/release/bslc --reps 5
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))

PY = r"""
import json, sys, time
t0 = time.perf_counter()
import bslc
t1 = time.perf_counter()
a = json.loads(sys.argv[1])
s = bslc.load(a["scene"], resolution=tuple(a["res"]))
t2 = time.perf_counter()
r = s.render(integrator=a["integrator"], spp=a["spp"], seed=0, threads=a["threads"], progress=False,
             variance=True)  # a RenderResult: its stats carry the renderer's own render time
t3 = time.perf_counter()
bslc.write(a["out"], r.image)
t4 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "load": t2 - t1, "render": t3 - t2, "write": t4 - t3,
                  "render_time": r.stats["time"]}))
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bslc", default=os.path.join(ROOT, "target", "release", "bslc"))
    ap.add_argument("--python", default=sys.executable)
    ap.add_argument("--scene", default=os.path.join(ROOT, "scenes", "sdg-mirror-caustic", "scene.xml"))
    ap.add_argument("--res", default="400x300")
    ap.add_argument("--integrator", default="bslc")
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--reps", type=int, default=5)
    a = ap.parse_args()
    w, h = (int(v) for v in a.res.split("x"))
    tmp = tempfile.mkdtemp(prefix="bslc-overhead-")
    cli_out, py_out = os.path.join(tmp, "cli.exr"), os.path.join(tmp, "py.exr")
    cli_cmd = [a.bslc, "render", a.scene, "--integrator", a.integrator, "--spp", str(a.spp),
               "--res", a.res, "--threads", str(a.threads), "--seed", "0", "--quiet", "-o", cli_out]
    args = json.dumps({"scene": a.scene, "res": [w, h], "integrator": a.integrator, "spp": a.spp,
                       "threads": a.threads, "out": py_out})
    import numpy as np
    import bslc
    cli, cli_rt, py, steps = [], [], [], []
    for _ in range(a.reps):
        t0 = time.perf_counter()
        subprocess.run(cli_cmd, check=True)
        cli.append(time.perf_counter() - t0)
        cli_rt.append(float(bslc.read(cli_out, all_channels=True).metadata["render_time"]))
        t0 = time.perf_counter()
        r = subprocess.run([a.python, "-c", PY, args], check=True, capture_output=True, text=True)
        py.append(time.perf_counter() - t0)
        steps.append(json.loads(r.stdout))
    same = np.array_equal(bslc.read(cli_out).view(np.uint32), bslc.read(py_out).view(np.uint32))
    mc, mp = statistics.median(cli), statistics.median(py)
    med = {k: statistics.median(s[k] for s in steps) for k in steps[0]}
    print(f"scene {os.path.relpath(a.scene, ROOT)} {a.res} {a.integrator} spp {a.spp} threads {a.threads}, {a.reps} reps")
    print(f"CLI process wall:    median {mc:.3f} s  (all: {', '.join(f'{v:.3f}' for v in cli)})")
    print(f"Python process wall: median {mp:.3f} s  (all: {', '.join(f'{v:.3f}' for v in py)})")
    print("Python steps (median): " + ", ".join(f"{k} {v:.3f} s" for k, v in med.items()))
    print(f"overhead of the Python process vs the CLI: {100 * (mp / mc - 1):+.2f} %")
    # Fixed costs outside the render loop, per run (paired by repetition: less load noise).
    cli_fixed = statistics.median(c - r for c, r in zip(cli, cli_rt))
    py_fixed = statistics.median(p - s["render_time"] for p, s in zip(py, steps))
    call = statistics.median(s["render"] - s["render_time"] for s in steps)
    rt = statistics.median(s["render_time"] for s in steps)
    print(f"CLI outside its render loop (process wall - EXR render_time): median {cli_fixed:.3f} s")
    print(f"Python outside the render loop (process wall - render time): median {py_fixed:.3f} s")
    print(f"Scene.render() call beyond the render loop: median {1e3 * call:.1f} ms "
          f"= {100 * call / rt:.2f} % of the {rt:.3f} s render")
    print(f"render loop, CLI vs Python (median): {statistics.median(cli_rt):.3f} s vs {rt:.3f} s")
    print(f"same pixels: {same}")


if __name__ == "__main__":
    main()
