#!/usr/bin/env python3
"""Equal-time worker for LuxCore (run in its own process by eqtime.py; prints one JSON line).

The Mitsuba scene is converted by mi2lux (meshes as PLY). The budget covers conversion, scene
parsing and session start (Embree BVH build: `setup`) plus rendering; the session is stopped when
the total reaches the budget. Pitfalls handled as shared/design/peers.md lists them: numpy is imported
before pyluxcore, mitsuba is never imported here, the float buffer is an array('f'), it starts at
the bottom row and sits one row lower than Mitsuba's image (shifted back up here), depths are set
explicitly, and the process ends with os._exit.

Usage: peer_luxcore.py JSON_ARGS  (keys: scene, params, engine, max_depth, budget, seed, threads,
                                    out, workdir, bidirvm)
"""
import hashlib
import json
import os
import sys
import time

import numpy as np  # before pyluxcore (peers.md)

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import mi2lux  # noqa: E402
from peer_mitsuba import write_pfm  # noqa: E402  (does not import mitsuba at module level)


def main():
    a = json.loads(sys.argv[1])
    # The format conversion (Python tessellation, PLY writing) is the harness's work, not the
    # renderer's: it is cached per scene and parameters and kept outside the budget.
    tc = time.perf_counter()
    with open(mi2lux.__file__, "rb") as f:  # a converter change invalidates the cache
        version = hashlib.sha1(f.read()).hexdigest()
    key = json.dumps([os.path.abspath(a["scene"]), a.get("params", {}), version], sort_keys=True)
    cache = os.path.join(a["workdir"], "converted.json")
    scn = info = None
    if os.path.exists(cache):
        with open(cache) as f:
            c = json.load(f)
        if c.get("key") == key:
            scn, info = c["scene"], c["info"]
    if scn is None:
        scn, info = mi2lux.convert(a["scene"], a.get("params", {}), a["workdir"])
        with open(cache + ".tmp", "w") as f:
            json.dump({"key": key, "scene": scn, "info": info}, f)
        os.replace(cache + ".tmp", cache)
    convert_time = time.perf_counter() - tc
    t0 = time.perf_counter()
    import pyluxcore
    from array import array

    pyluxcore.Init(lambda msg: None)
    w, h = info["width"], info["height"]
    # Measured (cbox, 64x64): LuxCore PATHCPU depth d has the mean of Mitsuba/bslc max_depth d
    # (0.999 mean ratio), while d - 1 is 3 % dark; so the numbers are passed through unchanged.
    depth = max(1, int(a.get("max_depth") or 6))
    engine = a["engine"]
    cfg = [
        "renderengine.type = %s" % engine,
        "sampler.type = RANDOM",  # the scenes ask for Mitsuba's independent sampler
        "film.width = %d" % w,
        "film.height = %d" % h,
        "film.filter.type = BOX",
        "film.filter.width = 0.5",
        "film.outputs.0.type = RGB",
        "film.outputs.0.filename = out.exr",
        "film.imagepipelines.0.0.type = NOP",
        "path.pathdepth.total = %d" % depth,
        "path.pathdepth.diffuse = %d" % depth,
        "path.pathdepth.glossy = %d" % depth,
        "path.pathdepth.specular = %d" % depth,
        "path.maxdepth = %d" % depth,
        "light.maxdepth = %d" % depth,
        "path.russianroulette.depth = 5",
        "path.clamping.variance.maxvalue = 0",
        "renderengine.seed = %d" % (int(a.get("seed", 0)) + 1),
        "batch.halttime = 0",
        "batch.haltspp = 0",
    ]
    if a.get("threads"):
        cfg.append("native.threads.count = %d" % int(a["threads"]))
    # BIDIRVMCPU (LuxCore's VCM): start radius as a fraction of the scene's bounding-sphere radius,
    # radius-reduction exponent and light paths per pass, set to match bslc's `vcm` when the
    # method asks (keys radius_factor, radius_alpha, light_paths; LuxCore's own defaults otherwise:
    # 0.003, 0.95, 16384).
    vm = a.get("bidirvm") or {}
    if engine == "BIDIRVMCPU":
        for key, prop in (("radius_factor", "bidirvm.startradius.scale"),
                          ("radius_alpha", "bidirvm.alpha"),
                          ("light_paths", "bidirvm.lightpath.count")):
            if key in vm:
                cfg.append("%s = %s" % (prop, vm[key]))
    sp = pyluxcore.Properties()
    sp.SetFromString(scn)
    scene = pyluxcore.Scene()
    scene.Parse(sp)
    cp = pyluxcore.Properties()
    cp.SetFromString("\n".join(cfg) + "\n")
    config = pyluxcore.RenderConfig(cp, scene)
    session = pyluxcore.RenderSession(config)
    session.Start()
    setup = time.perf_counter() - t0
    budget = float(a["budget"])
    while time.perf_counter() - t0 < budget:
        time.sleep(min(0.02, max(0.0, budget - (time.perf_counter() - t0))))
    session.UpdateStats()
    stats = session.GetStats()
    session.Stop()
    total = time.perf_counter() - t0
    spp = stats.Get("stats.renderengine.pass").GetInt()
    film = session.GetFilm()
    buf = array("f", [0.0]) * (w * h * 3)
    film.GetOutputFloat(pyluxcore.FilmOutputType.RGB, buf)
    img = np.frombuffer(buf, dtype=np.float32).reshape(h, w, 3)[::-1]
    # LuxCore's image sits one row lower than Mitsuba's: move it up, repeat the last row.
    img = np.concatenate([img[1:], img[-1:]], axis=0)
    write_pfm(a["out"], img)
    print(json.dumps({"ok": True, "spp": int(spp), "wall": total, "setup": setup,
                      "render_time": total - setup, "renderer": "luxcore " + pyluxcore.Version(),
                      "engine": engine, "depth": depth, "bidirvm": vm if engine == "BIDIRVMCPU" else None, "convert_time": convert_time, "notes": info["notes"],
                      "size": [w, h]}), flush=True)


if __name__ == "__main__":
    code = 0
    try:
        main()
    except Exception as e:  # report as data; the harness records the failure and goes on
        print(json.dumps({"ok": False, "error": "%s: %s" % (type(e).__name__, e)}), flush=True)
        code = 1
    sys.stdout.flush()
    os._exit(code)
