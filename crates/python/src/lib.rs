//! `bslc._native`: the Rust side of the `bslc` Python package (PyO3, abi3).
//!
//! Deliberately thin: it loads scenes, renders pass ranges into exact films, merges and
//! serialises films, reads/writes images and computes `bslc compare`'s metrics, all through the
//! same library functions the command line uses (so a Python render and a CLI render of the same
//! seed and spp are the same bits). Argument defaults, numpy arrays, progress bars and the result
//! object live in the Python layer (`python/bslc/__init__.py`).
//!
//! Rendering releases the GIL and runs on its own thread; the calling thread wakes every
//! [`POLL`] to deliver progress and to run Python's signal handlers, so Ctrl-C (or an exception
//! raised by the progress callback) sets the render's cancel flag, which stops it within one
//! 16×16 tile, and the exception propagates. No Rust panic crosses into Python: a panicking
//! render thread becomes a `RuntimeError`.

use bslc_core::film::Film;
use bslc_core::integrator::factory::{create_integrator, CullOverrides, IntegratorOverrides};
use bslc_core::integrator::{Budget, Progress, RenderControl};
use bslc_core::{build_scene, BuildOptions, LoadedScene};
use bslc_imageio::Image;
use bslc_scene::Diagnostic;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

create_exception!(bslc, Error, PyException, "Base class of bslc's own errors.");
create_exception!(
    bslc,
    SceneError,
    Error,
    "The scene is malformed or inconsistent; the message has file:line:col and a caret excerpt."
);
create_exception!(
    bslc,
    Unsupported,
    Error,
    "The scene uses a feature bslc does not have (message `unsupported: ...`, with location)."
);

/// How often the waiting thread delivers progress and checks for signals.
const POLL: Duration = Duration::from_millis(20);

/// A scene-loading error as the matching Python exception.
fn build_error(e: bslc_core::BuildError) -> PyErr {
    if e.unsupported {
        Unsupported::new_err(e.message)
    } else {
        SceneError::new_err(e.message)
    }
}

/// An integrator-building error: without a location in the scene file it is about the
/// arguments the caller passed (an unknown integrator name, culling options for another
/// integrator: `ValueError`); located, it is the scene's (`Unsupported` or `SceneError`).
fn integrator_error(d: &Diagnostic, scene: &LoadedScene) -> PyErr {
    let message = d.render(&scene.desc.sources);
    if d.span.is_none() {
        PyValueError::new_err(message)
    } else if d.message.starts_with("unsupported") {
        Unsupported::new_err(message)
    } else {
        SceneError::new_err(message)
    }
}

/// Marks the render as finished and unparks the waiting thread when dropped (also when the
/// render thread unwinds).
struct Wake<'a>(&'a AtomicBool, std::thread::Thread);

impl Drop for Wake<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
        self.1.unpark();
    }
}

/// A loaded scene, ready to render any number of times.
#[pyclass(module = "bslc._native", frozen)]
struct NativeScene {
    loaded: Arc<LoadedScene>,
    path: String,
}

#[pymethods]
impl NativeScene {
    #[new]
    #[pyo3(signature = (path, params, strict=false, resolution=None))]
    fn new(
        py: Python<'_>,
        path: PathBuf,
        params: Vec<(String, String)>,
        strict: bool,
        resolution: Option<(u32, u32)>,
    ) -> PyResult<NativeScene> {
        if let Some((w, h)) = resolution {
            if w == 0 || h == 0 || w > 65536 || h > 65536 {
                return Err(PyValueError::new_err(format!(
                    "resolution must be (width, height) in 1..=65536, got ({w}, {h})"
                )));
            }
        }
        for (k, _) in &params {
            if k.is_empty() {
                return Err(PyValueError::new_err(
                    "scene parameter names must not be empty",
                ));
            }
        }
        let opts = BuildOptions { strict, resolution };
        let loaded = py
            .detach(|| build_scene(&path, &params, &opts))
            .map_err(build_error)?;
        Ok(NativeScene {
            loaded: Arc::new(loaded),
            path: path.display().to_string(),
        })
    }

    #[getter]
    fn width(&self) -> u32 {
        self.loaded.scene.camera.width
    }

    #[getter]
    fn height(&self) -> u32 {
        self.loaded.scene.camera.height
    }

    /// The scene's sample count (its `<sampler>`'s `sample_count`).
    #[getter]
    fn spp(&self) -> u32 {
        self.loaded.scene.spp
    }

    #[getter]
    fn path(&self) -> String {
        self.path.clone()
    }

    /// Loading warnings (unused properties ...), rendered with file:line:col.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.loaded.warnings.clone()
    }

    /// The integrator type of the scene file (`None`: none given, bslc renders with `path`).
    #[getter]
    fn scene_integrator(&self) -> Option<String> {
        self.loaded
            .integrator
            .map(|i| self.loaded.desc.object(i).type_name.clone())
    }

    /// Renders passes `[first_pass, first_pass + n)` (n from `spp`, or as many as `time` seconds
    /// allow) into a new film. Returns `(film, info)`. `progress(done, total, elapsed)` is called
    /// from this thread with the GIL held.
    #[pyo3(signature = (
        integrator=None, spp=None, time=None, seed=0, threads=None, max_depth=None, aovs=false,
        c=None, c_rel=None, alpha_max=None, rng=None, culling=None, technique=None, first_pass=0,
        progress=None, anisotropic=None, light_alpha_min=None
    ))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        integrator: Option<String>,
        spp: Option<u32>,
        time: Option<f64>,
        seed: u64,
        threads: Option<usize>,
        max_depth: Option<i64>,
        aovs: bool,
        c: Option<f64>,
        c_rel: Option<f64>,
        alpha_max: Option<f64>,
        rng: Option<String>,
        culling: Option<bool>,
        technique: Option<String>,
        first_pass: u32,
        progress: Option<Py<PyAny>>,
        anisotropic: Option<bool>,
        light_alpha_min: Option<f64>,
    ) -> PyResult<(NativeFilm, Bound<'py, PyDict>)> {
        let loaded = self.loaded.clone();
        if spp == Some(0) {
            return Err(PyValueError::new_err("spp must be at least 1"));
        }
        if let Some(t) = time {
            if !(t > 0.0 && t.is_finite()) {
                return Err(PyValueError::new_err(
                    "time must be a positive number of seconds",
                ));
            }
        }
        if threads == Some(0) {
            return Err(PyValueError::new_err("threads must be at least 1"));
        }
        let budget = match (spp, time) {
            (Some(_), Some(_)) => {
                return Err(PyValueError::new_err("give spp or time, not both"));
            }
            (_, Some(t)) => Budget::Time(Duration::from_secs_f64(t), None),
            (Some(n), None) => Budget::Samples(n),
            (None, None) => Budget::Samples(loaded.scene.spp),
        };
        if let Budget::Samples(n) = budget {
            if first_pass.checked_add(n).is_none() {
                return Err(PyValueError::new_err("first_pass + spp overflows"));
            }
        }
        let overrides = IntegratorOverrides {
            type_name: integrator,
            max_depth,
            aovs,
            cull: CullOverrides {
                c,
                c_rel,
                alpha_max,
                rng,
                culling,
                technique,
                anisotropic,
                light_alpha_min,
            },
            ..Default::default()
        };
        let (mut integ, warnings) = create_integrator(&loaded.desc, loaded.integrator, &overrides)
            .map_err(|d| integrator_error(&d, &loaded))?;
        let warnings: Vec<String> = warnings
            .iter()
            .map(|w| w.render(&loaded.desc.sources))
            .collect();
        let pool = match threads {
            Some(t) => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(t)
                    .build()
                    .map_err(|e| PyRuntimeError::new_err(format!("cannot start threads: {e}")))?,
            ),
            None => None,
        };
        let cancel = AtomicBool::new(false);
        let finished = AtomicBool::new(false);
        let passes_done = AtomicU32::new(0);
        let elapsed_us = AtomicU64::new(0);
        let total = match budget {
            Budget::Samples(n) => Some(n),
            Budget::Time(..) => None,
        };
        let (result, stop) = py.detach(|| {
            std::thread::scope(|s| {
                // The render thread wakes this one when it finishes, so the result is returned
                // at once rather than at the next poll.
                let waiter = std::thread::current();
                let worker = s.spawn(|| {
                    let _wake = Wake(&finished, waiter);
                    let mut run = || {
                        let control = RenderControl {
                            first_pass,
                            film: None,
                            cancel: Some(&cancel),
                        };
                        integ.render_with(&loaded.scene, budget, seed, control, |p: &Progress| {
                            elapsed_us.store(p.elapsed.as_micros() as u64, Ordering::Relaxed);
                            passes_done.store(p.passes_done, Ordering::Relaxed);
                        })
                    };
                    match &pool {
                        Some(pool) => pool.install(run),
                        None => run(),
                    }
                });
                let mut reported = u32::MAX;
                let mut stop: Option<PyErr> = None;
                loop {
                    let finished = finished.load(Ordering::Acquire);
                    let polled = Python::attach(|py| -> PyResult<()> {
                        py.check_signals()?;
                        let done = passes_done.load(Ordering::Relaxed);
                        if let Some(cb) = &progress {
                            if done != reported {
                                reported = done;
                                let secs = elapsed_us.load(Ordering::Relaxed) as f64 * 1e-6;
                                cb.call1(py, (done, total, secs))?;
                            }
                        }
                        Ok(())
                    });
                    if let Err(e) = polled {
                        cancel.store(true, Ordering::Relaxed);
                        stop = Some(e);
                        break;
                    }
                    if finished {
                        break;
                    }
                    std::thread::park_timeout(POLL);
                }
                (worker.join(), stop)
            })
        });
        if let Some(e) = stop {
            // Ctrl-C (KeyboardInterrupt) or the progress callback's exception: the render was
            // cancelled (whole passes only) and its film is dropped.
            return Err(e);
        }
        let out = result.map_err(|_| {
            PyRuntimeError::new_err("internal error: the render panicked (please report)")
        })?;
        let info = PyDict::new(py);
        info.set_item("integrator", integ.name())?;
        info.set_item("passes", out.passes)?;
        info.set_item("first_pass", first_pass)?;
        info.set_item("next_pass", out.next_pass)?;
        info.set_item("time", out.elapsed.as_secs_f64())?;
        info.set_item("interrupted", out.interrupted)?;
        let stats = PyList::empty(py);
        for (k, v) in &out.statistics {
            stats.append((k, v))?;
        }
        info.set_item("statistics", stats)?;
        info.set_item("non_finite", out.non_finite.counts.to_vec())?;
        info.set_item("warnings", warnings)?;
        info.set_item(
            "metadata",
            bslc_core::output::render_metadata(
                integ.name(),
                out.passes,
                out.elapsed,
                seed,
                &self.path,
            ),
        )?;
        Ok((NativeFilm { film: out.film }, info))
    }
}

/// The exact state of a render's film (fixed-point sums over its passes).
#[pyclass(module = "bslc._native", frozen)]
struct NativeFilm {
    film: Film,
}

fn f32_bytes<'py>(py: Python<'py>, v: &[f32]) -> Bound<'py, PyBytes> {
    let mut b = Vec::with_capacity(4 * v.len());
    for x in v {
        b.extend_from_slice(&x.to_ne_bytes());
    }
    PyBytes::new(py, &b)
}

#[pymethods]
impl NativeFilm {
    #[getter]
    fn width(&self) -> u32 {
        self.film.width
    }

    #[getter]
    fn height(&self) -> u32 {
        self.film.height
    }

    #[getter]
    fn passes(&self) -> u32 {
        self.film.passes
    }

    #[getter]
    fn aov_names(&self) -> Vec<String> {
        self.film.aov_names.clone()
    }

    /// The image as interleaved RGB float32 (native byte order).
    fn image<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        f32_bytes(py, &self.film.image())
    }

    /// The per-pixel variance of the mean, interleaved RGB float32.
    fn variance<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        f32_bytes(py, &self.film.variance_of_mean())
    }

    /// The AOV channels as (name, float32 plane) pairs, in the film's order.
    fn aovs<'py>(&self, py: Python<'py>) -> Vec<(String, Bound<'py, PyBytes>)> {
        bslc_core::output::aov_channels(&self.film)
            .into_iter()
            .map(|(n, d)| (n, f32_bytes(py, &d)))
            .collect()
    }

    /// The exact state as bytes (to ship a pass range's result between processes).
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.film.to_bytes())
    }

    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<NativeFilm> {
        Film::from_bytes(data)
            .map(|film| NativeFilm { film })
            .map_err(PyValueError::new_err)
    }

    /// Writes the film exactly as `bslc render -o path` does (same channels and pixels).
    #[pyo3(signature = (path, variance, metadata, exposure=0.0))]
    fn write(
        &self,
        py: Python<'_>,
        path: PathBuf,
        variance: bool,
        metadata: Vec<(String, String)>,
        exposure: f32,
    ) -> PyResult<()> {
        let image = bslc_core::output::film_image(&self.film, variance);
        py.detach(|| write_checked(&path, &image, &metadata, exposure))
    }
}

/// Merges films of disjoint pass ranges of one render (exact: any order gives the same bits).
#[pyfunction]
fn merge_films(films: Vec<PyRef<'_, NativeFilm>>) -> PyResult<NativeFilm> {
    let mut it = films.iter();
    let first = it
        .next()
        .ok_or_else(|| PyValueError::new_err("merge_films needs at least one film"))?;
    let mut film = first.film.clone();
    for f in it {
        film.merge(&f.film).map_err(PyValueError::new_err)?;
    }
    Ok(NativeFilm { film })
}

fn write_checked(
    path: &std::path::Path,
    image: &Image,
    metadata: &[(String, String)],
    exposure: f32,
) -> PyResult<()> {
    if !exposure.is_finite() {
        return Err(PyValueError::new_err("exposure must be finite"));
    }
    bslc_imageio::write_image(path, image, metadata, exposure).map_err(|e| {
        use bslc_imageio::ImageErrorKind as K;
        let msg = format!("cannot write '{}': {e}", path.display());
        match e.kind {
            K::Unsupported => PyValueError::new_err(msg),
            _ => PyOSError::new_err(msg),
        }
    })
}

/// Channel planes from Python: (name, float32 bytes of width·height samples).
fn image_from_planes(
    width: usize,
    height: usize,
    channels: Vec<(String, Vec<u8>)>,
) -> PyResult<Image> {
    let n = width
        .checked_mul(height)
        .filter(|&n| n > 0)
        .ok_or_else(|| PyValueError::new_err("image must have a positive size"))?;
    let mut image = Image::new(width, height);
    for (name, bytes) in channels {
        if bytes.len() != 4 * n {
            return Err(PyValueError::new_err(format!(
                "channel '{name}' has {} bytes, expected {} (float32 {width}x{height})",
                bytes.len(),
                4 * n
            )));
        }
        let data = bytes
            .chunks_exact(4)
            .map(|c| f32::from_ne_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        image.add_channel(name, data);
    }
    Ok(image)
}

/// Writes planes as an image (format by extension: .exr keeps every channel and the metadata).
#[pyfunction]
#[pyo3(signature = (path, width, height, channels, metadata, exposure=0.0))]
fn write_image(
    py: Python<'_>,
    path: PathBuf,
    width: usize,
    height: usize,
    channels: Vec<(String, Vec<u8>)>,
    metadata: Vec<(String, String)>,
    exposure: f32,
) -> PyResult<()> {
    let image = image_from_planes(width, height, channels)?;
    image.validate().map_err(PyValueError::new_err)?;
    py.detach(|| write_checked(&path, &image, &metadata, exposure))
}

/// A read image: (width, height, [(name, float32 plane bytes)], metadata pairs).
type ReadResult<'py> = (
    usize,
    usize,
    Vec<(String, Bound<'py, PyBytes>)>,
    Vec<(String, String)>,
);

/// Reads an image file (EXR with its string metadata; PFM, PNG, HDR ... as linear floats).
#[pyfunction]
fn read_image<'py>(py: Python<'py>, path: PathBuf) -> PyResult<ReadResult<'py>> {
    let is_exr = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    let read = py.detach(|| {
        if is_exr {
            bslc_imageio::read_exr_with_metadata(&path)
        } else {
            bslc_imageio::read_image(&path).map(|i| (i, Vec::new()))
        }
    });
    let (img, meta) = read.map_err(|e| {
        use bslc_imageio::ImageErrorKind as K;
        let msg = format!("cannot read image: {e}");
        match e.kind {
            K::Io => PyOSError::new_err(msg),
            _ => PyValueError::new_err(msg),
        }
    })?;
    let channels = img
        .channels
        .iter()
        .map(|c| (c.name.clone(), f32_bytes(py, &c.data)))
        .collect();
    Ok((img.width, img.height, channels, meta))
}

fn metrics_dict<'py>(
    py: Python<'py>,
    m: &bslc_imageio::metrics::Metrics,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("mse", m.mse)?;
    d.set_item("rel_mse", m.rel_mse)?;
    d.set_item("rel_mse_robust", m.rel_mse_robust)?;
    d.set_item("mean", m.mean.to_vec())?;
    d.set_item("mean_ratio", m.mean_ratio.to_vec())?;
    Ok(d)
}

/// `bslc compare`'s metrics of `image` against `reference`, each given as (width, height,
/// channel planes); the keys are those of `bslc compare --json`'s image entries.
#[pyfunction]
#[pyo3(signature = (reference, image, region=None, trim=0.001, ztest=false))]
fn compare<'py>(
    py: Python<'py>,
    reference: (usize, usize, Vec<(String, Vec<u8>)>),
    image: (usize, usize, Vec<(String, Vec<u8>)>),
    region: Option<String>,
    trim: f64,
    ztest: bool,
) -> PyResult<Bound<'py, PyDict>> {
    use bslc_imageio::metrics as m;
    if !(0.0..0.5).contains(&trim) {
        return Err(PyValueError::new_err("trim must be in [0, 0.5)"));
    }
    let r = image_from_planes(reference.0, reference.1, reference.2)?;
    let x = image_from_planes(image.0, image.1, image.2)?;
    if (r.width, r.height) != (x.width, x.height) {
        return Err(PyValueError::new_err(format!(
            "size mismatch: image is {}x{} but the reference is {}x{}",
            x.width, x.height, r.width, r.height
        )));
    }
    let rp = m::to_rgb("reference", &r).map_err(PyValueError::new_err)?;
    let xp = m::to_rgb("image", &x).map_err(PyValueError::new_err)?;
    let all: Vec<usize> = (0..r.width * r.height).collect();
    let region_px = match &region {
        Some(s) => Some(m::parse_region(s, r.width, r.height).map_err(PyValueError::new_err)?),
        None => None,
    };
    let z = if ztest {
        let rv = m::variance_planes("reference", &r).map_err(PyValueError::new_err)?;
        let xv = m::variance_planes("image", &x).map_err(PyValueError::new_err)?;
        Some(m::ztest(&xp, &xv, &rp, &rv))
    } else {
        None
    };
    let d = metrics_dict(py, &m::metrics(&xp, &rp, &all, trim))?;
    d.set_item("non_finite", xp.non_finite)?;
    d.set_item("reference_non_finite", rp.non_finite)?;
    match &region_px {
        Some(px) => d.set_item("region", metrics_dict(py, &m::metrics(&xp, &rp, px, trim))?)?,
        None => d.set_item("region", py.None())?,
    }
    match z {
        Some(z) => {
            let zd = PyDict::new(py);
            zd.set_item("tested", z.tested)?;
            zd.set_item("pass_fraction", z.pass_fraction)?;
            zd.set_item("worst_z", z.worst_z)?;
            zd.set_item("block", m::ZTEST_BLOCK)?;
            zd.set_item("block_tested", z.block_tested)?;
            zd.set_item("block_pass_fraction", z.block_pass_fraction)?;
            zd.set_item("mean_rel_diff", z.mean_rel_diff)?;
            zd.set_item("mean_z", z.mean_z)?;
            d.set_item("ztest", zd)?;
        }
        None => d.set_item("ztest", py.None())?,
    }
    Ok(d)
}

/// Names of the non-finite counters of the render info, in order.
#[pyfunction]
fn non_finite_names() -> Vec<&'static str> {
    bslc_core::integrator::TECHNIQUE_NAMES.to_vec()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("SceneError", py.get_type::<SceneError>())?;
    m.add("Unsupported", py.get_type::<Unsupported>())?;
    m.add_class::<NativeScene>()?;
    m.add_class::<NativeFilm>()?;
    m.add_function(wrap_pyfunction!(merge_films, m)?)?;
    m.add_function(wrap_pyfunction!(write_image, m)?)?;
    m.add_function(wrap_pyfunction!(read_image, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(non_finite_names, m)?)?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
