#!/usr/bin/env python3
"""Dask scaling of bslc.dask on one machine, and the cost per pass range (docs/python.md).

Measures, for the same frame (SPP passes):
  T1      the single-process render with one thread (Scene.render(threads=1)),
  T_W(p)  bslc.dask.render on a LocalCluster of W single-threaded worker processes with ranges of
          p passes (the cluster is started before the timing; the scene's first load on each
          worker is included, as it is in a real run),
and derives the overhead per range from wall time, o = (W * T_W - T1) / R (R = number of ranges),
and from CPU time, which a machine shared with other jobs does not distort: the CPU seconds of
all worker processes and of the client process (which hosts the LocalCluster's scheduler) during
the render, minus T1's CPU seconds, per range (task dispatch, scene cache lookup, film
serialisation, transfer, deserialisation and the merge on the client). Also times the client's
share per range (Film.from_bytes + merge) alone, which is serial and bounds the scaling on N
machines.

    python3 crates/python/bench/dask_scaling.py --spp 32 --res 200x150
"""
import argparse
import os
import statistics
import time

import numpy as np

import bslc
import bslc.dask
from bslc import _native

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))


def _null_range(n):
    """A task shaped like a range without the rendering: returns a film-sized bytes object."""
    return bytes(n)


def null_ranges(client, nbytes, count=48):
    """Wall and CPU seconds per task of `count` tasks that each return `nbytes` (dispatch,
    result transfer to the client), all workers busy."""
    w0, c0, t0 = client.run(time.process_time), time.process_time(), time.perf_counter()
    futs = [client.submit(_null_range, nbytes, pure=False) for _ in range(count)]
    from distributed import as_completed
    for f in as_completed(futs):
        f.result()
    t1, c1, w1 = time.perf_counter(), time.process_time(), client.run(time.process_time)
    return (t1 - t0) / count, sum(w1[k] - w0[k] for k in w0) / count, (c1 - c0) / count


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default=os.path.join(ROOT, "scenes", "sdg-mirror-caustic", "scene.xml"))
    ap.add_argument("--res", default="200x150")
    ap.add_argument("--integrator", default="bslc")
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--chunks", default="1,4,16")
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--merge", default="tree", choices=("tree", "client"))
    a = ap.parse_args()
    from distributed import Client, LocalCluster

    w, h = (int(v) for v in a.res.split("x"))
    scene = bslc.load(a.scene, resolution=(w, h))
    t0, c0 = time.perf_counter(), time.process_time()
    ref = scene.render(integrator=a.integrator, spp=a.spp, seed=0, threads=1, progress=False)
    t1, c1 = time.perf_counter() - t0, time.process_time() - c0
    print(f"scene {os.path.relpath(a.scene, ROOT)} {a.res} {a.integrator}, {a.spp} spp")
    print(f"T1 (one process, 1 thread): {t1:.3f} s = {1e3 * t1 / a.spp:.1f} ms per pass; "
          f"CPU {c1:.3f} s = {1e3 * c1 / a.spp:.1f} ms per pass")
    film, _ = scene.render_film(1, integrator=a.integrator)
    blob = film.to_bytes()
    reps = 20
    t0 = time.perf_counter()
    for _ in range(reps):
        f2 = _native.NativeFilm.from_bytes(blob)
        _native.merge_films([film, f2])
    client_cost = (time.perf_counter() - t0) / reps
    print(f"film state: {len(blob) / 1e6:.2f} MB per range; client from_bytes + merge: {1e3 * client_cost:.1f} ms per range")
    rows = []
    for workers in (1, 2):
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=":0") as cluster, Client(cluster) as client:
            for nbytes, what in ((len(blob), f"{len(blob) / 1e6:.2f} MB result to the client"),
                                 (16, "16-byte result")):
                nw, nwc, ncc = null_ranges(client, nbytes)
                print(f"W={workers}: a null task (dispatch + {what}): wall {1e3 * nw:.1f} ms per "
                      f"task, CPU workers {1e3 * nwc:.1f} ms + client/scheduler {1e3 * ncc:.1f} ms",
                      flush=True)
            for p in (int(c) for c in a.chunks.split(",")):
                times, cpus, ccpus = [], [], []
                for _ in range(a.reps):
                    w0, cc0 = client.run(time.process_time), time.process_time()
                    t0 = time.perf_counter()
                    img = bslc.dask.render(a.scene, spp=a.spp, integrator=a.integrator, seed=0,
                                           client=client, chunks=p, resolution=(w, h), progress=False,
                                           merge=a.merge)
                    times.append(time.perf_counter() - t0)
                    cc1, w1 = time.process_time(), client.run(time.process_time)
                    cpus.append(sum(w1[k] - w0[k] for k in w0))
                    ccpus.append(cc1 - cc0)
                    assert np.array_equal(img.view(np.uint32), ref.view(np.uint32)), "not bit-identical"
                tw = statistics.median(times)
                wc, cc = statistics.median(cpus), statistics.median(ccpus)
                ranges = -(-a.spp // p)
                o = (workers * tw - t1) / ranges
                ow = (wc - c1) / ranges
                rows.append((workers, p, ranges, tw, t1 / tw, o))
                print(f"W={workers} passes/range={p:3d} ranges={ranges:3d}: T_W {tw:.3f} s "
                      f"(runs {', '.join(f'{t:.3f}' for t in times)}), speed-up {t1 / tw:.2f}, "
                      f"overhead per range: wall {1e3 * o:.0f} ms; CPU workers {1e3 * ow:.0f} ms "
                      f"+ client/scheduler {1e3 * cc / ranges:.0f} ms", flush=True)
    print("all distributed images bit-identical to the single-process render: True")


if __name__ == "__main__":
    main()
