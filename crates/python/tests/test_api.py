"""The Python API against the command line: same bits, same errors; interrupts and the GIL."""

import json
import os
import re
import signal
import threading
import time

import numpy as np
import pytest

import bslc
from conftest import run_cli

RES = (40, 30)


def bits(a):
    return np.ascontiguousarray(a, dtype=np.float32).view(np.uint32)


@pytest.mark.parametrize(
    "integrator,extra",
    [("bslc", ["--variance"]), ("path", ["--variance", "--aovs"]), ("bdpt", [])],
)
def test_numpy_equals_cli_exr_bit_for_bit(cli, sdg, tmp_path, integrator, extra):
    out = tmp_path / "cli.exr"
    run_cli(cli, "render", sdg, "-D", "mirror_alpha=0.001", "--integrator", integrator,
            "--spp", "3", "--seed", "7", "--res", f"{RES[0]}x{RES[1]}", "--quiet", "-o", str(out),
            *extra)
    from_cli = bslc.read(out, all_channels=True)
    scene = bslc.load(sdg, mirror_alpha=0.001, resolution=RES)
    res = scene.render(integrator=integrator, spp=3, seed=7, variance="--variance" in extra,
                       aovs="--aovs" in extra, progress=False)
    img = res.image if isinstance(res, bslc.RenderResult) else res
    assert img.dtype == np.float32 and img.shape == (RES[1], RES[0], 3)
    assert img.mean() > 0.0
    assert np.array_equal(bits(img), bits(from_cli)), "image differs from the CLI's EXR"
    if "--variance" in extra:
        assert res.variance is not None and res.variance.max() > 0.0
        assert np.array_equal(bits(res.variance), bits(from_cli.variance))
    if "--aovs" in extra:
        assert sorted(res.aovs) == sorted(from_cli.aovs)
        for name, plane in res.aovs.items():
            assert np.array_equal(bits(plane), bits(from_cli.aovs[name])), name
    # bslc.write of the result writes the same channels the CLI writes.
    if isinstance(res, bslc.RenderResult):
        mine = tmp_path / "py.exr"
        bslc.write(mine, res)
        back = bslc.read(mine, all_channels=True)
        assert np.array_equal(bits(back.image), bits(from_cli))
        assert sorted(back.aovs) == sorted(from_cli.aovs)
        assert back.metadata["spp"] == "3" and back.metadata["integrator"] == integrator
        assert set(back.metadata) == set(from_cli.metadata)


def test_result_object_and_progress(sdg):
    scene = bslc.load(sdg, resolution=RES)
    calls = []
    r = scene.render(integrator="bslc", spp=4, seed=1, variance=True,
                     progress=lambda d, t, s: calls.append((d, t)))
    assert isinstance(r, bslc.RenderResult)
    assert r.stats["spp"] == 4 and r.stats["integrator"] == "bslc" and r.stats["time"] > 0
    # The culling counters and technique shares the CLI prints.
    assert any("cull" in k for k in r.stats["statistics"]), r.stats["statistics"]
    assert r.stats["non_finite"]["culling"] == 0
    assert r.metadata["seed"] == "1" and r.metadata["spp"] == "4"
    assert calls and calls[-1] == (4, 4)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)
    # numpy.asarray(result) is the image; the same seed gives the same bits on one thread.
    one = scene.render(integrator="bslc", spp=4, seed=1, threads=1, progress=False)
    assert np.array_equal(bits(np.asarray(r)), bits(one))


def test_write_read_roundtrip_and_formats(tmp_path):
    rng = np.random.default_rng(3)
    img = rng.random((5, 7, 3), dtype=np.float32)
    for ext in ("exr", "pfm"):
        p = tmp_path / f"a.{ext}"
        bslc.write(p, img, metadata={"note": "x"})
        back = bslc.read(p)
        assert np.array_equal(bits(back), bits(img)), ext
    assert bslc.read(tmp_path / "a.exr", all_channels=True).metadata["note"] == "x"
    bslc.write(tmp_path / "a.png", img)
    assert bslc.read(tmp_path / "a.png").shape == (5, 7, 3)
    with pytest.raises(ValueError):
        bslc.write(tmp_path / "a.txt", img)
    with pytest.raises(ValueError):
        bslc.write(tmp_path / "b.exr", np.zeros((4, 4, 2), np.float32))
    with pytest.raises(OSError):
        bslc.read(tmp_path / "missing.exr")
    with pytest.raises(OSError):
        bslc.write(tmp_path / "no" / "dir.exr", img)


def test_compare_equals_cli_compare(cli, tmp_path):
    rng = np.random.default_rng(5)
    ref = rng.random((12, 16, 3), dtype=np.float32)
    img = ref * np.float32(1.05) + rng.normal(0, 0.02, ref.shape).astype(np.float32)
    bslc.write(tmp_path / "ref.exr", ref)
    bslc.write(tmp_path / "img.exr", img)
    r = run_cli(cli, "compare", str(tmp_path / "ref.exr"), str(tmp_path / "img.exr"), "--json",
                "--region", "2,3,5,4")
    want = json.loads(r.stdout)["images"][0]
    got = bslc.compare(ref, img, region=(2, 3, 5, 4))
    for k in ("mse", "rel_mse", "rel_mse_robust"):
        assert got[k] == pytest.approx(want[k], rel=1e-6), k
        assert got["region"][k] == pytest.approx(want["region"][k], rel=1e-6), k
    assert got["mean_ratio"] == pytest.approx(want["mean_ratio"], rel=1e-6)
    # Paths work too, and an image against itself has no error.
    same = bslc.compare(tmp_path / "ref.exr", ref)
    assert same["mse"] == 0.0 and same["mean_ratio"] == [1.0, 1.0, 1.0]
    with pytest.raises(ValueError, match="size mismatch"):
        bslc.compare(ref, ref[:5])
    with pytest.raises(ValueError, match="variance"):
        bslc.compare(ref, img, ztest=True)


def scene_file(tmp_path, body):
    p = tmp_path / "scene.xml"
    p.write_text(body)
    return p


GOOD_HEAD = '<scene version="3.0.0">\n<sensor type="perspective"><film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>\n'


@pytest.mark.parametrize(
    "body,exc,line",
    [
        # malformed XML: the unclosed element is reported where the parser notices.
        ('<scene version="3.0.0">\n<shape type="rectangle">\n</scene>\n', bslc.SceneError, 3),
        (GOOD_HEAD + '<shape type="sphere"><float name="radius" value="big"/></shape>\n</scene>\n',
         bslc.SceneError, 3),
        (GOOD_HEAD + '<shape type="teapot"/>\n</scene>\n', bslc.Unsupported, 3),
        (GOOD_HEAD + '<shape type="sphere"><float name="radius" value="$r"/></shape>\n</scene>\n',
         bslc.SceneError, 3),
    ],
    ids=["malformed", "ill-typed", "unsupported", "unresolved-param"],
)
def test_scene_errors_carry_the_cli_message(cli, tmp_path, body, exc, line):
    p = scene_file(tmp_path, body)
    with pytest.raises(exc) as info:
        bslc.load(p)
    assert type(info.value) is exc
    msg = str(info.value)
    assert re.search(rf"scene\.xml:{line}:\d+: error: ", msg), msg
    assert "^" in msg, f"no caret excerpt: {msg}"
    r = run_cli(cli, "info", str(p), check=False)
    assert r.returncode == 2
    assert r.stderr.strip() == msg.strip()


def test_errors_of_the_scene_integrator_and_bad_arguments(tmp_path, sdg):
    p = scene_file(tmp_path, GOOD_HEAD + '<integrator type="path"><integer name="rr_depth" value="0"/></integrator>\n<shape type="sphere"/>\n</scene>\n')
    with pytest.raises(bslc.SceneError, match=r"scene\.xml:3:\d+: error: rr_depth"):
        bslc.load(p).render(spp=1, progress=False)
    u = scene_file(tmp_path, GOOD_HEAD + '<integrator type="volpath"/>\n<shape type="sphere"/>\n</scene>\n')
    with pytest.raises(bslc.Unsupported, match=r"scene\.xml:3:\d+: error: unsupported: integrator"):
        bslc.load(u)
    with pytest.raises(bslc.SceneError, match="cannot read scene file"):
        bslc.load(tmp_path / "missing.xml")
    scene = bslc.load(sdg, resolution=(8, 6))
    with pytest.raises(ValueError, match="spp"):
        scene.render(spp=0)
    with pytest.raises(TypeError):
        scene.render(spp="4")
    with pytest.raises(ValueError, match="not both"):
        scene.render(spp=4, time=1.0)
    with pytest.raises(ValueError, match="time"):
        scene.render(time=-1.0)
    with pytest.raises(ValueError, match="integrator 'nope'"):
        scene.render(integrator="nope", spp=1)
    with pytest.raises(ValueError, match="bslc and bslcvcm integrators only"):
        scene.render(integrator="path", spp=1, c=0.1)
    with pytest.raises(ValueError, match="rng"):
        scene.render(integrator="bslc", spp=1, rng="bogus")
    with pytest.raises(TypeError, match="light_paths"):
        scene.render(integrator="bslc", spp=1, light_paths=4)
    with pytest.raises(TypeError):
        bslc.load(sdg, mirror_alpha=[1])
    with pytest.raises(TypeError):
        bslc.load(sdg, resolution=8)
    with pytest.raises(ValueError):
        bslc.load(sdg, resolution=(0, 8))
    with pytest.raises(TypeError):
        scene.render(spp=1, progress="yes")


def test_ctrl_c_interrupts_a_render_within_a_second(sdg):
    scene = bslc.load(sdg, resolution=(64, 48))
    sent = []

    def interrupt():
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(0.5, interrupt)
    timer.start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        scene.render(integrator="bslc", spp=1_000_000, progress=False)  # hours if not stopped
    caught = time.perf_counter()
    timer.join()
    assert sent, "the timer did not fire"
    assert caught - sent[0] < 1.0, f"interrupt took {caught - sent[0]:.3f} s"
    assert caught - t0 < 5.0


def test_progress_callback_exception_stops_the_render(sdg):
    scene = bslc.load(sdg, resolution=(32, 24))

    def boom(done, total, secs):
        if done >= 2:
            raise RuntimeError("stop here")

    t0 = time.perf_counter()
    with pytest.raises(RuntimeError, match="stop here"):
        scene.render(integrator="path", spp=1_000_000, progress=boom)
    assert time.perf_counter() - t0 < 10.0


def test_render_releases_the_gil(sdg):
    scene = bslc.load(sdg, resolution=(64, 48))
    ticks = [0]
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks[0] += 1
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    time.sleep(0.05)
    before = ticks[0]
    t0 = time.perf_counter()
    scene.render(integrator="path", time=1.0, progress=False)
    elapsed = time.perf_counter() - t0
    during = ticks[0] - before
    stop.set()
    t.join()
    # 1 ms sleeps: up to ~1000 ticks per second when the thread runs freely (fewer on a loaded
    # machine, where a sleep overshoots), none if the render held the GIL.
    assert elapsed >= 1.0
    assert during >= 50 * elapsed, f"{during} ticks in {elapsed:.2f} s: the GIL was held"
