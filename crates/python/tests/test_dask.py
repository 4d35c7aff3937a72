"""bslc.dask: a frame's pass ranges rendered on a Dask cluster merge to the single-process bits,
also when a worker is killed mid-render."""

import os
import signal
import time

import numpy as np
import pytest

import bslc

distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed")
import bslc.dask  # noqa: E402

RES = (40, 30)
SPP = 8


def bits(a):
    return np.ascontiguousarray(a, dtype=np.float32).view(np.uint32)


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        with distributed.Client(cluster) as c:
            yield c


@pytest.fixture(scope="module")
def single(sdg):
    scene = bslc.load(sdg, mirror_alpha=0.001, resolution=RES)
    return scene.render(integrator="bslc", spp=SPP, seed=11, variance=True, progress=False)


def test_split_passes():
    assert bslc.dask.split_passes(10, 4, 2) == [(0, 4), (4, 4), (8, 2)]
    assert bslc.dask.split_passes(10, [3, 7], 2) == [(0, 3), (3, 7)]
    assert bslc.dask.split_passes(3, None, 8) == [(0, 1), (1, 1), (2, 1)]
    assert bslc.dask.split_passes(10, None, 2) == [(0, 2), (2, 2)] + [(a, 1) for a in range(4, 10)]
    with pytest.raises(ValueError):
        bslc.dask.split_passes(10, [3, 3], 2)
    with pytest.raises(ValueError):
        bslc.dask.split_passes(10, 0, 2)


@pytest.mark.parametrize(
    "chunks,merge,fan_in",
    [(None, "tree", 8), (1, "tree", 3), ([5, 1, 2], "tree", 2), (1, "client", 8)],
    ids=["auto", "one-pass-tree3", "uneven-tree2", "one-pass-client"],
)
def test_two_worker_cluster_is_bit_identical(client, sdg, single, chunks, merge, fan_in):
    seen = []
    r = bslc.dask.render(sdg, spp=SPP, integrator="bslc", seed=11, client=client, chunks=chunks,
                         variance=True, resolution=RES, mirror_alpha=0.001, merge=merge,
                         fan_in=fan_in, progress=lambda d, t, s: seen.append((d, t)))
    assert np.array_equal(bits(r.image), bits(single.image))
    assert np.array_equal(bits(r.variance), bits(single.variance))
    ranges = r.stats["ranges"]
    assert sum(s["spp"] for s in ranges) == SPP
    assert sorted(s["first_pass"] for s in ranges) == [a for a, _ in bslc.dask.split_passes(SPP, chunks, 2)]
    assert seen[-1] == (SPP, SPP)
    assert r.metadata["spp"] == str(SPP)


def test_shared_path_and_embedded_local_cluster(sdg, single):
    img = bslc.dask.render(sdg, spp=SPP, integrator="bslc", seed=11, assets="shared",
                           resolution=RES, mirror_alpha=0.001, progress=False)
    assert np.array_equal(bits(img), bits(single.image))


def test_errors_reach_the_client(client, sdg, tmp_path):
    with pytest.raises(bslc.SceneError):
        bslc.dask.render(tmp_path / "missing.xml", spp=2, client=client)
    bad = tmp_path / "scene.xml"
    bad.write_text('<scene version="3.0.0">\n<shape type="teapot"/>\n</scene>\n')
    with pytest.raises(bslc.Unsupported, match=r"scene\.xml:2:"):
        bslc.dask.render(bad, spp=2, client=client)  # raised on the worker, re-raised here
    with pytest.raises(ValueError):
        bslc.dask.render(sdg, spp=2, client=client, assets="ftp")
    with pytest.raises(ValueError):
        bslc.dask.render(sdg, spp=2, client=client, merge="pairwise")
    with pytest.raises(TypeError):
        bslc.dask.render(sdg, spp=2, client=client, options={"light_paths": 3})


def test_killing_a_worker_mid_render_gives_the_same_image(sdg):
    spp = 12
    reference = bslc.load(sdg, resolution=(64, 48)).render(
        integrator="bslc", spp=spp, seed=4, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        with distributed.Client(cluster) as c:
            pids = c.run(os.getpid)  # worker address -> process id
            before = set(pids.values())
            killed = []

            def kill_one(done, total, secs):
                if not killed:
                    # A range has finished; the others are running or queued on both workers.
                    # Kill (SIGKILL: no clean shutdown) a worker that has ranges assigned: its
                    # running range and the results it holds are lost; the nanny starts a new
                    # worker and the scheduler reruns the lost ranges.
                    busy = {a: t for a, t in c.processing().items() if t and a in pids}
                    if busy:  # else: try again when the next range completes
                        addr = sorted(busy)[0]
                        os.kill(pids[addr], signal.SIGKILL)
                        killed.append((pids[addr], busy[addr]))

            r = bslc.dask.render(sdg, spp=spp, integrator="bslc", seed=4, client=c, chunks=1,
                                 variance=True, resolution=(64, 48), progress=kill_one)
            deadline = time.time() + 30
            while len(c.nthreads()) < 2 and time.time() < deadline:
                time.sleep(0.2)
            after = set(c.run(os.getpid).values())
    assert killed and killed[0][1], "no worker was killed while it had ranges to render"
    assert killed[0][0] not in after, "the killed worker is still there"
    assert after != before
    assert np.array_equal(bits(r.image), bits(reference))
