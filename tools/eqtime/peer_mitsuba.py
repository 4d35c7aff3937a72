#!/usr/bin/env python3
"""Equal-time worker for Mitsuba 3 (run in its own process by eqtime.py; prints one JSON line).

Mitsuba has no time budget, so the image is accumulated from chunks of a fixed spp with distinct
seeds (an equal-weight mean of independent estimates) until the next chunk would overrun the budget.
The budget covers everything after `import mitsuba`: scene loading (BVH build) and the first chunk's
JIT compilation count inside it and are reported separately (`setup`: load time plus the first
chunk's excess over the second, the kernel-compile estimate).

Usage: peer_mitsuba.py JSON_ARGS   (keys: scene, params, integrator, max_depth, budget, seed,
                                     threads, variant, out, res)
"""
import json
import os
import sys
import time


def write_pfm(path, img):
    """RGB float32 PFM (little endian, bottom row first, as the format says)."""
    import numpy as np

    img = np.ascontiguousarray(img[:, :, :3], dtype="<f4")
    h, w = img.shape[:2]
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(b"PF\n%d %d\n-1.0\n" % (w, h))
        f.write(img[::-1].tobytes())
    os.replace(tmp, path)


def main():
    a = json.loads(sys.argv[1])
    variant = a.get("variant") or "llvm_ad_rgb"
    llvm = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
    if variant.startswith("llvm") and "DRJIT_LIBLLVM_PATH" not in os.environ:
        if os.path.exists(llvm):
            os.environ["DRJIT_LIBLLVM_PATH"] = llvm
        else:
            variant = "scalar_rgb"
    import numpy as np
    import drjit as dr
    import mitsuba as mi

    mi.set_variant(variant)
    threads = int(a.get("threads") or 0)
    if threads > 0:
        dr.set_thread_count(threads)
    t0 = time.perf_counter()
    params = {k: str(v) for k, v in a.get("params", {}).items()}
    scene = mi.load_file(a["scene"], **params)
    integ = {"type": a["integrator"]}
    if a.get("max_depth") is not None:
        integ["max_depth"] = int(a["max_depth"])
    integrator = mi.load_dict(integ)
    t_load = time.perf_counter() - t0
    w, h = scene.sensors()[0].film().crop_size()
    chunk = max(1, int(round(a.get("chunk_samples", 262144) / (w * h))))
    budget = float(a["budget"])
    seed = int(a["seed"])
    acc = None
    spp = 0
    times = []
    k = 0
    while True:
        tc = time.perf_counter()
        img = mi.render(scene, integrator=integrator, spp=chunk, seed=(seed * 1000003 + k) % 2**32)
        arr = np.array(img, dtype=np.float64)
        times.append(time.perf_counter() - tc)
        acc = arr if acc is None else acc + arr
        spp += chunk
        k += 1
        elapsed = time.perf_counter() - t0
        per_chunk = times[-1] if len(times) == 1 else min(times[1:])
        if elapsed + per_chunk > budget:
            break
    total = time.perf_counter() - t0
    jit = max(0.0, times[0] - min(times[1:])) if len(times) > 1 else 0.0
    write_pfm(a["out"], (acc / k).astype(np.float32))
    print(
        json.dumps(
            {
                "ok": True,
                "spp": spp,
                "wall": total,
                "setup": t_load + jit,
                "load": t_load,
                "jit_estimate": jit,
                "render_time": total - t_load,
                "variant": variant,
                "chunk_spp": chunk,
                "renderer": "mitsuba " + mi.__version__,
                "size": [w, h],
            }
        ),
        flush=True,
    )


if __name__ == "__main__":
    try:
        main()
    except Exception as e:  # report as data; the harness records the failure and goes on
        print(json.dumps({"ok": False, "error": "%s: %s" % (type(e).__name__, e)}), flush=True)
        sys.exit(1)
