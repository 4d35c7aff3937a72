"""Distributed rendering of one frame on a Dask cluster.

    import bslc.dask
    img = bslc.dask.render("scene.xml", spp=1024, integrator="bslc", seed=0)   # LocalCluster
    img = bslc.dask.render("scene.xml", spp=1024, client=Client("tcp://head:8786"))

How: the frame's passes ``0 .. spp`` are split into ranges (``chunks``); each range is one Dask
task that renders passes ``[a, b)`` on a worker into an exact fixed-point film and returns the
film's bytes; merge tasks on the workers add the films up in a tree (``fan_in`` at a time) and the
client receives one film (``merge="client"``: every range's film goes to the client). Passes are seeded by their index and the film sums are
exact integers, so the merged image is bit-identical to ``bslc.load(...).render(spp=spp,
seed=seed)`` and to ``bslc render`` with the same arguments, for any split, any order of
completion and any number of workers. A lost worker loses only its ranges: Dask reruns them on
another worker (``retries``), and since a range's result depends only on its pass indices the
image is still the same bits.

Scene files reach the workers in one of two ways (``assets``):

* ``"bytes"`` (default): the directory containing the scene file (with every subdirectory:
  meshes, textures, included files) is packed into a tar archive, broadcast to the workers once
  per render (``Client.scatter``), and unpacked on each worker into its temporary directory under
  a name derived from the archive's SHA-256 (reused by later renders of the same files). Files
  referenced outside that directory (``../``) are not shipped: use ``"shared"`` for such scenes.
* ``"shared"``: the scene path is passed as is; it must name the same files on every worker (a
  shared or network filesystem mounted at the same path, or one machine).

Every range loads the scene once per worker process (cached), so the overhead of a range is one
task round trip plus the transfer of its film to the worker that merges it (16 bytes per pixel
and value: (4 + AOVs + 9) x 16 bytes per pixel, 25 MB at 400x300); choose ranges of enough
passes to amortise it (see docs/python.md).
"""

from __future__ import annotations

import hashlib
import io
import os
import tarfile
import tempfile
import threading
import time as _time
import uuid
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

import bslc
from . import _native

__all__ = ["render", "split_passes"]

# Worker-side caches (per worker process): unpacked asset archives and loaded scenes.
_lock = threading.Lock()
_scenes: Dict[Tuple, "bslc.Scene"] = {}
_SCENE_CACHE = 2


def split_passes(spp: int, chunks: Union[None, int, Sequence[int]], workers: int) -> List[Tuple[int, int]]:
    """The pass ranges ``(first, count)`` covering ``0 .. spp``. ``chunks``: passes per range
    (int), explicit range lengths (a sequence summing to spp), or None: about four ranges per
    worker thread (so a slow or lost worker delays only a small part of the frame)."""
    if chunks is None:
        n = max(1, min(spp, 4 * max(1, workers)))
        base, extra = divmod(spp, n)
        sizes = [base + (1 if i < extra else 0) for i in range(n)]
    elif isinstance(chunks, (int, np.integer)) and not isinstance(chunks, bool):
        if chunks < 1:
            raise ValueError(f"chunks must be at least 1 pass per range, got {chunks}")
        sizes = [min(int(chunks), spp - a) for a in range(0, spp, int(chunks))]
    else:
        sizes = [int(c) for c in chunks]
        if any(c < 1 for c in sizes) or sum(sizes) != spp:
            raise ValueError(f"chunks must be positive range lengths summing to spp={spp}, got {list(chunks)}")
    ranges, a = [], 0
    for c in sizes:
        ranges.append((a, c))
        a += c
    return ranges


def _pack(directory: str) -> bytes:
    """The directory as an uncompressed tar archive (names relative to it, sorted: the same files
    give the same bytes and so the same cache key)."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w", format=tarfile.PAX_FORMAT) as tar:
        for root, dirs, files in os.walk(directory):
            dirs.sort()
            for name in sorted(files):
                full = os.path.join(root, name)
                info = tar.gettarinfo(full, arcname=os.path.relpath(full, directory))
                info.mtime, info.uid, info.gid, info.uname, info.gname = 0, 0, 0, "", ""
                if info.isfile():
                    with open(full, "rb") as f:
                        tar.addfile(info, f)
    return buf.getvalue()


def _unpack(key: str, blob: bytes) -> str:
    """Unpacks an asset archive once per machine (keyed by its hash); returns the directory."""
    target = os.path.join(tempfile.gettempdir(), f"bslc-dask-{key[:24]}")
    if os.path.isdir(target):
        return target
    staging = tempfile.mkdtemp(prefix=f"bslc-dask-{key[:24]}-", dir=tempfile.gettempdir())
    with tarfile.open(fileobj=io.BytesIO(blob), mode="r") as tar:
        for m in tar.getmembers():
            # Only plain files and directories with relative names inside the target.
            if not (m.isfile() or m.isdir()) or os.path.isabs(m.name) or ".." in m.name.split("/"):
                raise bslc.SceneError(f"asset archive member {m.name!r} is not a plain relative file")
        tar.extractall(staging)
    try:
        os.rename(staging, target)  # atomic: concurrent workers on one machine race safely
    except OSError:
        if not os.path.isdir(target):
            raise
    return target


def _scene(scene_file: str, defs: Tuple[Tuple[str, str], ...], resolution, strict: bool) -> "bslc.Scene":
    key = (scene_file, defs, resolution, strict)
    with _lock:
        s = _scenes.get(key)
    if s is None:
        s = bslc.load(scene_file, params=dict(defs), resolution=resolution, strict=strict)
        with _lock:
            while len(_scenes) >= _SCENE_CACHE:
                _scenes.pop(next(iter(_scenes)))
            _scenes[key] = s
    return s


def _render_range(assets, scene_rel: str, asset_key: Optional[str], defs, resolution, strict: bool,
                  first: int, count: int, options: Dict[str, Any]) -> Tuple[bytes, Dict[str, Any]]:
    """One task: passes ``[first, first + count)`` on this worker. Returns the film's exact bytes
    and the range's statistics."""
    t0 = _time.perf_counter()
    if asset_key is None:
        scene_file = scene_rel  # shared path
    else:
        scene_file = os.path.join(_unpack(asset_key, assets), scene_rel)
    scene = _scene(scene_file, defs, resolution, strict)
    t1 = _time.perf_counter()
    film, info = scene.render_film(count, first_pass=first, **options)
    stats = bslc._stats(info)
    stats["load_time"] = t1 - t0
    stats["task_time"] = _time.perf_counter() - t0
    try:
        from distributed import get_worker

        stats["worker"] = get_worker().address
    except (ImportError, ValueError):
        stats["worker"] = None
    stats["pid"] = os.getpid()
    return film.to_bytes(), [stats]


def _merge_parts(*parts: Tuple[bytes, List[Dict[str, Any]]]) -> Tuple[bytes, List[Dict[str, Any]]]:
    """A merge task: the films of several ranges (or of earlier merges) as one film, with all
    their ranges' statistics. Exact, so the tree's shape does not change the bits."""
    films = [_native.NativeFilm.from_bytes(b) for b, _ in parts]
    stats = [s for _, st in parts for s in st]
    return _native.merge_films(films).to_bytes(), stats


def render(
    scene_path: Union[str, os.PathLike],
    spp: Optional[int] = None,
    integrator: Optional[str] = None,
    seed: int = 0,
    client: Any = None,
    chunks: Union[None, int, Sequence[int]] = None,
    *,
    variance: bool = False,
    aovs: bool = False,
    max_depth: Optional[int] = None,
    threads: int = 1,
    options: Optional[Mapping[str, Any]] = None,
    assets: str = "bytes",
    resolution: Optional[Tuple[int, int]] = None,
    strict: bool = False,
    retries: int = 3,
    merge: str = "tree",
    fan_in: int = 8,
    progress: bslc.ProgressArg = None,
    **params: Any,
) -> Union[np.ndarray, "bslc.RenderResult"]:
    """Renders ``spp`` passes of the scene on a Dask cluster; returns what
    :meth:`bslc.Scene.render` returns for the same arguments, bit for bit.

    ``client``: a ``distributed.Client``; None starts an embedded ``LocalCluster`` (one
    single-threaded worker process per core) for this call. ``chunks``: see
    :func:`split_passes`. ``threads``: render threads per task (a Dask worker with n threads
    runs n tasks at once, so 1 fills it). ``options``: integrator options (``c``,
    ``alpha_max``, ``rng``, ``culling``, ``technique``, ``anisotropic``). ``assets``: ``"bytes"`` or
    ``"shared"`` (see the module docs). ``retries``: reruns of a range whose worker was lost or
    failed. ``merge``: ``"tree"`` merges the ranges' films on the workers, ``fan_in`` at a time,
    and sends the client one film; ``"client"`` sends every range's film to the client, which
    merges them as they arrive (the same bits either way). ``progress``: as in
    :meth:`bslc.Scene.render`, advanced as ranges complete.
    ``params``: the scene's ``-D`` parameters.
    """
    try:
        import distributed
    except ImportError as e:  # pragma: no cover - depends on the installation
        raise ImportError("bslc.dask needs dask.distributed: pip install 'dask[distributed]'") from e
    if assets not in ("bytes", "shared"):
        raise ValueError(f"assets must be 'bytes' or 'shared', got {assets!r}")
    if merge not in ("tree", "client"):
        raise ValueError(f"merge must be 'tree' or 'client', got {merge!r}")
    fan_in = bslc._check_int("fan_in", fan_in, 2)
    scene_path = os.path.abspath(os.fspath(scene_path))
    if not os.path.isfile(scene_path):
        raise bslc.SceneError(f'error: cannot read scene file "{scene_path}": not a file')
    defs = tuple(sorted((str(k), bslc._param_value(str(k), v)) for k, v in params.items()))
    res = None
    if resolution is not None:
        w, h = resolution
        res = (int(w), int(h))
    opts: Dict[str, Any] = dict(options or {})
    unknown = sorted(set(opts) - set(bslc.INTEGRATOR_OPTIONS))
    if unknown:
        raise TypeError(f"unknown integrator option(s) {', '.join(unknown)}; supported: {', '.join(bslc.INTEGRATOR_OPTIONS)}")
    opts.update(integrator=integrator, seed=seed, threads=threads, max_depth=max_depth, aovs=bool(aovs))
    if spp is None:
        # The scene's own sample count (loading checks the scene before any work is sent).
        spp = bslc.load(scene_path, params=dict(defs), resolution=res, strict=strict).spp
    spp = bslc._check_int("spp", spp, 1)
    retries = bslc._check_int("retries", retries, 0)

    own_cluster = None
    if client is None:
        from distributed import Client, LocalCluster

        own_cluster = LocalCluster(
            n_workers=os.cpu_count() or 1, threads_per_worker=1, processes=True,
            dashboard_address=":0",
        )
        client = Client(own_cluster)
    try:
        nthreads = sum(client.nthreads().values()) or 1
        ranges = split_passes(spp, chunks, nthreads)
        if assets == "bytes":
            blob = _pack(os.path.dirname(scene_path))
            key = hashlib.sha256(blob).hexdigest()
            data = client.scatter(blob, broadcast=True, hash=False)
            rel = os.path.basename(scene_path)
        else:
            data, key, rel = None, None, scene_path
        token = uuid.uuid4().hex[:12]
        t0 = _time.perf_counter()
        futures = [
            client.submit(
                _render_range, data, rel, key, defs, res, strict, a, n, opts,
                key=f"bslc-range-{token}-{a}", retries=retries, pure=False,
            )
            for a, n in ranges
        ]
        passes = {f.key: n for f, (_, n) in zip(futures, ranges)}
        final = None
        if merge == "tree":
            level, depth = futures, 0
            while len(level) > 1:
                level = [
                    client.submit(_merge_parts, *level[i:i + fan_in],
                                  key=f"bslc-merge-{token}-{depth}-{i}", retries=retries, pure=False)
                    for i in range(0, len(level), fan_in)
                ]
                depth += 1
            final = level[0]
        bar = bslc._Progress(progress, desc="bslc.dask")
        films, range_stats, done = [], [], 0
        try:
            # Completion of every range drives the progress bar; with a tree merge their films
            # stay on the workers (as_completed does not fetch results).
            for fut in distributed.as_completed(futures):
                if merge == "client" or fut.status == "error":
                    blob_r, st = fut.result()  # raises the range's error, if any
                    films.append(_native.NativeFilm.from_bytes(blob_r))
                    range_stats += st
                done += passes[fut.key]
                if bar.active():
                    bar(done, spp, _time.perf_counter() - t0)
            if final is not None:
                blob_r, range_stats = final.result()
                films = [_native.NativeFilm.from_bytes(blob_r)]
        except BaseException:
            client.cancel(futures + ([final] if final is not None else []))
            raise
        finally:
            bar.close()
        wall = _time.perf_counter() - t0
        film = _native.merge_films(films)
    finally:
        if own_cluster is not None:
            client.close()
            own_cluster.close()
    if film.passes != spp:  # pragma: no cover - a broken merge would be a bug
        raise RuntimeError(f"merged {film.passes} passes, expected {spp}")
    if not (variance or aovs):
        return np.frombuffer(film.image(), dtype=np.float32).reshape(film.height, film.width, 3)
    range_stats.sort(key=lambda s: s["first_pass"])
    name = range_stats[0]["integrator"]
    info = {
        "passes": spp,
        "time": wall,
        "integrator": name,
        "first_pass": 0,
        "statistics": [],
        "non_finite": [sum(s["non_finite"][k] for s in range_stats) for k in _native.non_finite_names()],
        "warnings": range_stats[0]["warnings"],
        "metadata": [
            ("integrator", name),
            ("spp", str(spp)),
            ("render_time", f"{wall:.3f}"),
            ("seed", str(seed)),
            ("scene", scene_path),
            ("renderer", f"bslc {bslc.__version__}"),
        ],
    }
    extra = {
        "ranges": range_stats,
        "worker_time": sum(s["task_time"] for s in range_stats),
    }
    return bslc._result(film, info, variance, extra)
