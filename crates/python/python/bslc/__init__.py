"""bslc from Python: load Mitsuba 3 scenes, render them to numpy arrays, read/write/compare images.

    import bslc
    scene = bslc.load("scene.xml", mirror_alpha=1e-4)      # keyword arguments are -D parameters
    img = scene.render(integrator="bslc", spp=64, seed=0)  # float32 numpy array (H, W, 3)
    bslc.write("out.exr", img)
    print(bslc.compare(bslc.read("ref.exr"), img)["rel_mse"])

The image is bit-identical to ``bslc render`` with the same scene, parameters, integrator, seed
and spp (both go through the same library code; the tests check it). Distributed rendering over a
Dask cluster is in :mod:`bslc.dask`.

Errors: :class:`SceneError` (malformed scene; the message has ``file:line:col`` and a caret
excerpt, as the command line prints it), :class:`Unsupported` (a feature bslc lacks),
``ValueError``/``TypeError`` for bad arguments, ``OSError`` for files that cannot be read or
written. Rendering releases the GIL; Ctrl-C stops it within a tile and raises
``KeyboardInterrupt``.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._native import Error, SceneError, Unsupported

__all__ = [
    "Error",
    "SceneError",
    "Unsupported",
    "Scene",
    "RenderResult",
    "load",
    "write",
    "read",
    "compare",
    "__version__",
]

__version__ = _native.VERSION

#: Integrator options accepted as keyword arguments of :meth:`Scene.render` (the culling options
#: of the ``bslc`` integrator, as the command line's ``--cull-c`` ... flags). Every other
#: integrator property is read from the scene's ``<integrator>`` (parametrise it with ``$name``
#: and pass the value to :func:`load`).
INTEGRATOR_OPTIONS = ("c", "c_rel", "alpha_max", "rng", "culling", "technique", "anisotropic")

ProgressArg = Union[None, bool, Callable[[int, Optional[int], float], Any]]


def _param_value(name: str, v: Any) -> str:
    """A -D value as the XML parser expects it (Mitsuba's bool spelling, exact float repr)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float, str)):
        return str(v)
    if isinstance(v, np.generic):
        return str(v.item())
    if isinstance(v, os.PathLike):
        return os.fspath(v)
    raise TypeError(f"scene parameter {name!r}: expected bool, int, float or str, got {type(v).__name__}")


def _check_int(name: str, v: Any, minimum: int) -> Optional[int]:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise TypeError(f"{name} must be an int, got {type(v).__name__}")
    v = int(v)
    if v < minimum:
        raise ValueError(f"{name} must be at least {minimum}, got {v}")
    return v


class RenderResult:
    """A render's outputs: ``image`` (H, W, 3 float32), ``variance`` (of the mean, H, W, 3, or
    None), ``aovs`` (name -> H x W float32 plane, e.g. ``albedo.R``), ``stats`` (dict: spp, time,
    integrator, statistics as printed by the CLI, non-finite counts) and ``metadata`` (the EXR
    attributes). ``numpy.asarray(result)`` is the image."""

    def __init__(
        self,
        image: np.ndarray,
        variance: Optional[np.ndarray],
        aovs: Dict[str, np.ndarray],
        stats: Dict[str, Any],
        metadata: Dict[str, str],
        film: Any = None,
    ):
        self.image = image
        self.variance = variance
        self.aovs = aovs
        self.stats = stats
        self.metadata = metadata
        self._film = film

    def __array__(self, dtype=None, copy=None):
        return self.image if dtype is None else self.image.astype(dtype)

    def __repr__(self) -> str:
        h, w = self.image.shape[:2]
        return (
            f"RenderResult({w}x{h}, spp={self.stats.get('spp')}, "
            f"variance={self.variance is not None}, aovs={list(self.aovs)})"
        )


def _result(film: Any, info: Dict[str, Any], variance: bool, stats_extra=None) -> RenderResult:
    h, w = film.height, film.width
    image = np.frombuffer(film.image(), dtype=np.float32).reshape(h, w, 3)
    var = np.frombuffer(film.variance(), dtype=np.float32).reshape(h, w, 3) if variance else None
    aovs = {name: np.frombuffer(b, dtype=np.float32).reshape(h, w) for name, b in film.aovs()}
    stats = _stats(info)
    if stats_extra:
        stats.update(stats_extra)
    return RenderResult(image, var, aovs, stats, dict(info["metadata"]), film)


def _stats(info: Dict[str, Any]) -> Dict[str, Any]:
    names = _native.non_finite_names()
    return {
        "spp": info["passes"],
        "time": info["time"],
        "integrator": info["integrator"],
        "first_pass": info["first_pass"],
        "statistics": dict(info["statistics"]),
        "non_finite": dict(zip(names, info["non_finite"])),
        "warnings": list(info["warnings"]),
    }


class _Progress:
    """Progress reporting: a user callback, tqdm (when installed), or nothing."""

    def __init__(self, progress: ProgressArg, desc: str):
        self.callback = None
        self.bar = None
        if callable(progress) and not isinstance(progress, bool):
            self.callback = progress
        elif progress is None or progress is True:
            try:
                from tqdm.auto import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self.bar = tqdm(desc=desc, unit="spp", leave=False)
        elif progress is not False:
            raise TypeError("progress must be None, a bool or a callable(done, total, seconds)")

    def __call__(self, done: int, total: Optional[int], seconds: float) -> None:
        if self.callback is not None:
            self.callback(done, total, seconds)
        elif self.bar is not None:
            if total is not None and self.bar.total != total:
                self.bar.total = total
            self.bar.n = done
            self.bar.refresh()

    def active(self) -> bool:
        return self.callback is not None or self.bar is not None

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class Scene:
    """A loaded scene (see :func:`load`); render it any number of times."""

    def __init__(self, native: Any, params: Dict[str, str], strict: bool, resolution):
        self._native = native
        #: The -D parameters it was loaded with (name -> value string).
        self.params = params
        self._strict = strict
        self._resolution = resolution

    @property
    def path(self) -> str:
        return self._native.path

    @property
    def width(self) -> int:
        return self._native.width

    @property
    def height(self) -> int:
        return self._native.height

    @property
    def spp(self) -> int:
        """The scene's own sample count (used when render() gets neither spp nor time)."""
        return self._native.spp

    @property
    def warnings(self) -> List[str]:
        return self._native.warnings

    def __repr__(self) -> str:
        return f"bslc.Scene({self.path!r}, {self.width}x{self.height}, spp={self.spp})"

    def render(
        self,
        integrator: Optional[str] = None,
        spp: Optional[int] = None,
        time: Optional[float] = None,
        seed: int = 0,
        threads: Optional[int] = None,
        max_depth: Optional[int] = None,
        variance: bool = False,
        aovs: bool = False,
        progress: ProgressArg = None,
        first_pass: int = 0,
        **integrator_options: Any,
    ) -> Union[np.ndarray, RenderResult]:
        """Renders the scene; returns the image as a float32 array (H, W, 3), or a
        :class:`RenderResult` when ``variance`` or ``aovs`` is set.

        ``integrator``: ``path``, ``bdpt``, ``lvcbpt``, ``bslc``, ``ao``, ``normals`` (None: the
        scene's, keeping its settings, as ``bslc render --integrator``). ``spp`` or ``time``
        (seconds); neither: the scene's sample count. ``threads``: None = all cores (the image
        does not depend on it). ``progress``: None = a tqdm bar when tqdm is installed, False =
        none, or a callable ``(done, total, seconds)``. ``first_pass``: render passes
        ``[first_pass, first_pass + spp)`` of the frame (what :mod:`bslc.dask` distributes).
        ``integrator_options``: ``c``, ``alpha_max``, ``rng``, ``culling``, ``technique``,
        ``anisotropic`` of the ``bslc`` integrator.
        """
        result = self._render(
            integrator, spp, time, seed, threads, max_depth, aovs, progress, first_pass,
            integrator_options,
        )
        film, info = result
        if variance or aovs:
            return _result(film, info, variance)
        h, w = film.height, film.width
        return np.frombuffer(film.image(), dtype=np.float32).reshape(h, w, 3)

    def _render(self, integrator, spp, time, seed, threads, max_depth, aovs, progress,
                first_pass, options):
        unknown = sorted(set(options) - set(INTEGRATOR_OPTIONS))
        if unknown:
            raise TypeError(
                f"render() got unknown integrator option(s) {', '.join(unknown)}; "
                f"supported: {', '.join(INTEGRATOR_OPTIONS)} (other integrator properties come "
                "from the scene's <integrator>: parametrise them with $name and pass them to load())"
            )
        if integrator is not None and not isinstance(integrator, str):
            raise TypeError(f"integrator must be a str, got {type(integrator).__name__}")
        spp = _check_int("spp", spp, 1)
        seed = _check_int("seed", seed, 0)
        if seed is None:
            raise TypeError("seed must be an int")
        if seed >= 2**64:
            raise ValueError("seed must be below 2**64")
        threads = _check_int("threads", threads, 1)
        first_pass = _check_int("first_pass", first_pass, 0) or 0
        if first_pass >= 2**32:
            raise ValueError("first_pass must be below 2**32")
        if max_depth is not None:
            if isinstance(max_depth, bool) or not isinstance(max_depth, (int, np.integer)):
                raise TypeError("max_depth must be an int")
            max_depth = int(max_depth)
        if spp is not None and spp >= 2**32:
            raise ValueError("spp must be below 2**32")
        if time is not None:
            if isinstance(time, bool) or not isinstance(time, (int, float, np.number)):
                raise TypeError("time must be a number of seconds")
            time = float(time)
            if spp is not None:
                raise ValueError("give spp or time, not both")
        for name, kind in (("c", (int, float)), ("c_rel", (int, float)),
                           ("alpha_max", (int, float)), ("rng", str),
                           ("culling", bool), ("technique", str), ("anisotropic", bool)):
            v = options.get(name)
            if v is not None and (not isinstance(v, kind) or (kind != bool and isinstance(v, bool))):
                raise TypeError(f"integrator option {name} has the wrong type {type(v).__name__}")
        bar = _Progress(progress, desc=f"bslc {integrator or ''}".strip())
        try:
            return self._native.render(
                integrator=integrator, spp=spp, time=time, seed=seed, threads=threads,
                max_depth=max_depth, aovs=bool(aovs), first_pass=first_pass,
                progress=bar if bar.active() else None,
                c=None if options.get("c") is None else float(options["c"]),
                c_rel=None if options.get("c_rel") is None else float(options["c_rel"]),
                alpha_max=None if options.get("alpha_max") is None else float(options["alpha_max"]),
                rng=options.get("rng"), culling=options.get("culling"),
                technique=options.get("technique"), anisotropic=options.get("anisotropic"),
            )
        finally:
            bar.close()

    def render_film(self, spp: int, first_pass: int = 0, **kw: Any):
        """Passes ``[first_pass, first_pass + spp)`` as an exact film (``_native.NativeFilm``) and
        the render info; the building block of :mod:`bslc.dask`."""
        return self._render(
            kw.pop("integrator", None), spp, None, kw.pop("seed", 0), kw.pop("threads", None),
            kw.pop("max_depth", None), kw.pop("aovs", False), kw.pop("progress", False),
            first_pass, kw,
        )


def load(
    path: Union[str, os.PathLike],
    *,
    strict: bool = False,
    resolution: Optional[Tuple[int, int]] = None,
    params: Optional[Mapping[str, Any]] = None,
    **kwargs: Any,
) -> Scene:
    """Loads a Mitsuba 3 XML scene. Keyword arguments are ``-D`` parameters (``$name`` in the
    file); ``params`` takes them as a dict too (for names such as ``strict``). ``strict``: unused
    properties are errors. ``resolution``: (width, height) overriding the film's (``--res``).

    Raises :class:`SceneError` (with ``file:line:col`` and excerpt) or :class:`Unsupported`."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    merged: Dict[str, Any] = dict(params or {})
    merged.update(kwargs)
    defs = [(str(k), _param_value(str(k), v)) for k, v in merged.items()]
    res = None
    if resolution is not None:
        try:
            w, h = resolution
        except (TypeError, ValueError):
            raise TypeError("resolution must be a (width, height) pair") from None
        res = (_check_int("width", w, 1), _check_int("height", h, 1))
    native = _native.NativeScene(os.fspath(path), defs, strict=bool(strict), resolution=res)
    return Scene(native, dict(defs), bool(strict), res)


def _planes(img: Any) -> Tuple[int, int, List[Tuple[str, bytes]], Dict[str, str]]:
    """(width, height, channel planes, metadata) of an array (H, W, 3 or H, W) or a result."""
    meta: Dict[str, str] = {}
    extra: List[Tuple[str, np.ndarray]] = []
    if isinstance(img, RenderResult):
        meta = dict(img.metadata)
        if img.variance is not None:
            extra += [(f"variance.{c}", img.variance[..., k]) for k, c in enumerate("RGB")]
        extra += list(img.aovs.items())
        img = img.image
    a = np.asarray(img)
    if a.dtype.kind not in "fiu":
        raise TypeError(f"image must be a numeric array, got dtype {a.dtype}")
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4) or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"image must have shape (H, W), (H, W, 3) or (H, W, 4), got {a.shape}")
    names = {1: ["Y"], 3: ["R", "G", "B"], 4: ["R", "G", "B", "A"]}[a.shape[2]]
    h, w = a.shape[:2]
    planes = [(n, np.ascontiguousarray(a[..., k], dtype=np.float32).tobytes()) for k, n in enumerate(names)]
    for n, p in extra:
        p = np.asarray(p)
        if p.shape != (h, w):
            raise ValueError(f"channel {n} has shape {p.shape}, expected {(h, w)}")
        planes.append((n, np.ascontiguousarray(p, dtype=np.float32).tobytes()))
    return w, h, planes, meta


def write(
    path: Union[str, os.PathLike],
    img: Any,
    metadata: Optional[Mapping[str, Any]] = None,
    exposure: float = 0.0,
) -> None:
    """Writes an image (.exr, .png or .pfm, by extension; atomic). ``img``: an array (H, W, 3)
    or a :class:`RenderResult` (EXR then also stores its variance and AOV channels and its
    metadata, exactly as ``bslc render`` writes them). ``metadata``: extra EXR string
    attributes (override the result's)."""
    meta: Dict[str, str] = {}
    if isinstance(img, RenderResult) and img._film is not None:
        meta.update(img.metadata)
        if metadata:
            meta.update({str(k): str(v) for k, v in metadata.items()})
        img._film.write(os.fspath(path), img.variance is not None, list(meta.items()),
                        exposure=float(exposure))
        return
    w, h, planes, meta = _planes(img)
    if metadata:
        meta.update({str(k): str(v) for k, v in metadata.items()})
    _native.write_image(os.fspath(path), w, h, planes, list(meta.items()), exposure=float(exposure))


def read(path: Union[str, os.PathLike], all_channels: bool = False) -> Union[np.ndarray, RenderResult]:
    """Reads an image as linear float32: the colour channels as (H, W, 3), or with
    ``all_channels`` a :class:`RenderResult` with its variance (``variance.R/G/B``), other
    channels (in ``aovs``) and the EXR metadata."""
    w, h, channels, meta = _native.read_image(os.fspath(path))
    planes = {n: np.frombuffer(b, dtype=np.float32).reshape(h, w) for n, b in channels}
    colour = None
    for names in (("R", "G", "B"), ("Y", "Y", "Y")):
        if all(n in planes for n in names):
            colour = np.stack([planes[n] for n in names], axis=-1)
            break
    if colour is None:
        raise ValueError(f"{os.fspath(path)!r} has no colour channels (R,G,B or Y)")
    if not all_channels:
        return colour
    var = None
    if all(f"variance.{c}" in planes for c in "RGB"):
        var = np.stack([planes[f"variance.{c}"] for c in "RGB"], axis=-1)
    rest = {n: p for n, p in planes.items() if n not in ("R", "G", "B", "A", "Y") and not n.startswith("variance.")}
    return RenderResult(colour, var, rest, {}, dict(meta))


def compare(
    ref: Any,
    img: Any,
    region: Optional[Union[str, Sequence[int]]] = None,
    trim: float = 0.001,
    ztest: bool = False,
) -> Dict[str, Any]:
    """The metrics of ``bslc compare`` (its ``--json`` keys): ``mse``, ``rel_mse``,
    ``rel_mse_robust``, ``mean``, ``mean_ratio``, ``non_finite``, ``region`` (the same over
    ``region`` = (x, y, w, h) or None) and ``ztest`` (with ``ztest=True``: both need a variance,
    i.e. RenderResults rendered with ``variance=True`` or EXR files written with it). ``ref`` and
    ``img``: arrays, RenderResults or image paths."""

    def prep(x: Any):
        if isinstance(x, (str, os.PathLike)):
            x = read(x, all_channels=True)
        w, h, planes, _ = _planes(x)
        return (w, h, planes)

    if region is not None and not isinstance(region, str):
        region = ",".join(str(int(v)) for v in region)
    return _native.compare(prep(ref), prep(img), region=region, trim=float(trim), ztest=bool(ztest))
