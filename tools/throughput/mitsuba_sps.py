#!/usr/bin/env python3
"""Samples per second of Mitsuba 3 (llvm_ad_rgb) on one scene, setup excluded.

The scene is rendered once at the given spp (scene load and the JIT compile happen there), then
twice more with other seeds; the faster of those two warm renders gives the figures, as wall
seconds (`sps`) and CPU seconds of the process's threads (`sps_cpu`, process_time()). The
integrator, sampler, film and filter are the scene file's, with `-D`-style overrides.

Usage: mitsuba_sps.py SCENE.xml SPP THREADS [name=value ...]   (prints one JSON line)
"""
import json
import os
import sys
import time


def main():
    scene_path, spp, threads = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    params = dict(a.split("=", 1) for a in sys.argv[4:])
    llvm = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
    if os.path.exists(llvm):
        os.environ.setdefault("DRJIT_LIBLLVM_PATH", llvm)
    import drjit as dr
    import mitsuba as mi
    import numpy as np

    mi.set_variant("llvm_ad_rgb")
    dr.set_thread_count(threads)
    scene = mi.load_file(scene_path, **params)
    np.array(mi.render(scene, spp=spp, seed=0))  # load + JIT compile
    walls, cpus = [], []
    for k in range(2):
        t, c = time.perf_counter(), time.process_time()
        np.array(mi.render(scene, spp=spp, seed=1 + k))
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    w, h = scene.sensors()[0].film().crop_size()
    n = spp * w * h
    print(
        json.dumps(
            {
                "spp": spp,
                "size": [w, h],
                "wall": min(walls),
                "cpu": min(cpus),
                "sps": n / min(walls),
                "sps_cpu": n / min(cpus),
                "integrator": str(scene.integrator()).replace("\n", " "),
            }
        )
    )


if __name__ == "__main__":
    main()
