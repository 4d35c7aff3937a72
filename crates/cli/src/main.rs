//! The `bslc` command line: `render` a Mitsuba 3 scene to EXR/PNG/PFM, print `info` about it, or
//! `compare` images against a reference (relMSE and friends, see [`compare`]).
//!
//! Exit codes: 0 success, 2 bad input (scene errors, invalid arguments, unwritable output, a render
//! over the memory limit), 1 any other failure, 130 / 143 after SIGINT / SIGTERM. Output images are
//! written atomically, so a failed run never truncates an existing good image.
//!
//! Long renders: the first SIGINT or SIGTERM abandons the pass in flight (within one 16×16 tile
//! or light-path chunk), writes the image of the passes completed (its `spp` metadata says how
//! many, `interrupted` says why) and exits with 130 / 143; a second signal exits at once without
//! writing. `--checkpoint FILE` saves the exact render state every `--checkpoint-every` seconds
//! and on interrupt ([`checkpoint`]); `--resume FILE` continues it bit-identically. Before
//! rendering, the peak memory is estimated (`bslc_core::memory`) and an over-budget render is
//! refused ([`memory`]).

mod checkpoint;
mod compare;
mod memory;

use bslc_core::integrator::factory::{
    create_integrator, CullOverrides, IntegratorOverrides, MergeOverrides,
};
use bslc_core::integrator::{Budget, NonFinite, Progress, RenderControl, NON_FINITE_KEY};
use bslc_core::{build_scene, BuildOptions};
use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(
    name = "bslc",
    version,
    about = "Bidirectional path tracing with backward stochastic light culling"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene.
    Render(Box<RenderArgs>),
    /// Print what a scene contains (after loading and validation).
    Info(InfoArgs),
    /// Compare images against a reference: MSE, relMSE, robust relMSE, mean ratios.
    Compare(compare::CompareArgs),
}

#[derive(Args)]
struct SceneArgs {
    /// Scene parameter override, as Mitsuba's `-D name=value` (repeatable).
    #[arg(short = 'D', value_name = "NAME=VALUE")]
    define: Vec<String>,
    /// Treat warnings (e.g. unused properties) as errors.
    #[arg(long)]
    strict: bool,
    /// Override the film resolution, as WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH")]
    res: Option<String>,
}

#[derive(Args)]
struct RenderArgs {
    /// Mitsuba 3 XML scene file (optional with --resume: the checkpoint's scene).
    #[arg(required_unless_present = "resume")]
    scene_file: Option<PathBuf>,
    #[command(flatten)]
    scene: SceneArgs,
    /// Output image (.exr, .png or .pfm).
    #[arg(short, long, default_value = "out.exr")]
    output: PathBuf,
    /// Integrator, overriding the scene's (ao, normals, path, bdpt, lvcbpt, bslc, vcm, bslcvcm).
    #[arg(long)]
    integrator: Option<String>,
    /// Samples per pixel (overrides the scene's sampler).
    #[arg(long, conflicts_with = "time")]
    spp: Option<u32>,
    /// Render for this many seconds instead of a sample count.
    #[arg(long)]
    time: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Maximum path depth (Mitsuba semantics; overrides the scene's).
    #[arg(long)]
    max_depth: Option<i64>,
    /// Exposure in stops for PNG output.
    #[arg(long, default_value_t = 0.0)]
    exposure: f32,
    /// Also write the per-pixel variance of the mean as `variance.R/G/B` channels (EXR only).
    #[arg(long)]
    variance: bool,
    /// No progress bar or warnings.
    #[arg(long, short)]
    quiet: bool,
    /// Write AOVs (albedo, normal, depth) as extra EXR channels (path integrator).
    #[arg(long)]
    aovs: bool,
    /// bslc: an absolute C of the culling probability P = min(C·q/d², 1), scene units² (XML `c`;
    /// reproduces the talk; replaces the default relative C).
    #[arg(
        long = "cull-c",
        value_name = "C",
        help_heading = "Culling (bslc)",
        conflicts_with = "cull_c_rel"
    )]
    cull_c: Option<f64>,
    /// bslc: C relative to the squared radius of the scene's bounding sphere, C = c_rel·R² (XML
    /// `c_rel`; the default form, scale-free).
    #[arg(
        long = "cull-c-rel",
        value_name = "C_REL",
        help_heading = "Culling (bslc)"
    )]
    cull_c_rel: Option<f64>,
    /// bslc: largest GGX α of a culling-eligible (glossy) eye vertex (XML `alpha_max`).
    #[arg(long, value_name = "ALPHA", help_heading = "Culling (bslc)")]
    alpha_max: Option<f64>,
    /// bslc: light vertices on GGX conductors/rough dielectrics (no diffuse part) with
    /// max(α_u, α_v) below this are left out of the culling BVH; 0 keeps all (XML
    /// `light_alpha_min`, default 0.02).
    #[arg(long, value_name = "ALPHA", help_heading = "Culling (bslc)")]
    light_alpha_min: Option<f64>,
    /// bslc: random numbers of the hierarchical roulette: semi_stratified (default), f32, f64,
    /// precomputed (XML `rng`).
    #[arg(
        long = "cull-rng",
        value_name = "VARIANT",
        help_heading = "Culling (bslc)"
    )]
    cull_rng: Option<String>,
    /// bslc: visit every node of the culling BVH (same accepted set; verification; XML
    /// `culling` = false).
    #[arg(long, help_heading = "Culling (bslc)")]
    no_culling: bool,
    /// bslc: cull anisotropic GGX lobes with the isotropic lobe of α_u instead of their own
    /// (comparison baseline; XML `anisotropic` = false).
    #[arg(long, help_heading = "Culling (bslc)")]
    cull_isotropic: bool,
    /// bslc: techniques in the image: mis (default), cull_only, regular_cull_class (the last two
    /// estimate the same image by two estimators; XML `technique`).
    #[arg(long, value_name = "T", help_heading = "Culling (bslc)")]
    technique: Option<String>,
    /// vcm / bslcvcm: merging radius r_0 in scene units (XML `radius`; default radius-factor ×
    /// the scene's bounding-sphere radius).
    #[arg(long, value_name = "R", help_heading = "Merging (vcm, bslcvcm)")]
    radius: Option<f64>,
    /// vcm / bslcvcm: r_0 in pixel footprints at the depth of the scene's centre (XML
    /// `radius_pixels`; used when --radius is not given).
    #[arg(long, value_name = "K", help_heading = "Merging (vcm, bslcvcm)")]
    radius_pixels: Option<f64>,
    /// vcm / bslcvcm: r_0 relative to the scene's bounding-sphere radius (XML `radius_factor`,
    /// default 0.003).
    #[arg(long, value_name = "F", help_heading = "Merging (vcm, bslcvcm)")]
    radius_factor: Option<f64>,
    /// vcm / bslcvcm: exponent a of the radius schedule r_i = r_0·i^((a−1)/2), in (0, 1] (XML
    /// `radius_alpha`, default 0.75).
    #[arg(long, value_name = "A", help_heading = "Merging (vcm, bslcvcm)")]
    radius_alpha: Option<f64>,
    /// vcm / bslcvcm: techniques: vcm (default), vc (connections only), vm (merging only) (XML
    /// `mode`).
    #[arg(long, value_name = "MODE", help_heading = "Merging (vcm, bslcvcm)")]
    vcm_mode: Option<String>,
    /// Save the render state to FILE every --checkpoint-every seconds and on interrupt (resume
    /// it with --resume FILE).
    #[arg(long, value_name = "FILE", help_heading = "Long renders")]
    checkpoint: Option<PathBuf>,
    /// Seconds between checkpoints.
    #[arg(
        long,
        value_name = "SECONDS",
        default_value_t = 60.0,
        help_heading = "Long renders"
    )]
    checkpoint_every: f64,
    /// Continue the render saved in FILE (its scene and options; --spp/--time set a new total,
    /// any other option given must match the checkpoint's). Checkpoints go on to FILE.
    #[arg(long, value_name = "FILE", help_heading = "Long renders")]
    resume: Option<PathBuf>,
    /// lvcbpt / bslc: light paths per pass N_L (default: the pixel count; XML `light_paths`).
    /// The light cache's memory is proportional to it.
    #[arg(long, value_name = "N", help_heading = "Long renders")]
    light_paths: Option<u32>,
    /// Refuse to render when the estimated peak memory exceeds SIZE (bytes, or with K/M/G/T,
    /// powers of 1024). Default: 90 % of the memory available now (cgroup limit included).
    #[arg(long, value_name = "SIZE", help_heading = "Long renders")]
    max_memory: Option<String>,
}

#[derive(Args)]
struct InfoArgs {
    /// Mitsuba 3 XML scene file.
    scene_file: PathBuf,
    #[command(flatten)]
    scene: SceneArgs,
}

/// A failure with its exit code.
struct Failure {
    code: u8,
    message: String,
}

fn bad_input(message: impl Into<String>) -> Failure {
    Failure {
        code: 2,
        message: message.into(),
    }
}

fn main() -> ExitCode {
    let matches = Cli::command().get_matches();
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    let result = match cli.command {
        Command::Render(a) => {
            let sub = matches
                .subcommand_matches("render")
                .cloned()
                .unwrap_or_default();
            render(*a, &sub)
        }
        Command::Info(a) => info(a),
        Command::Compare(a) => compare::compare(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            if !f.message.is_empty() {
                eprintln!("{}", f.message.trim_end());
            }
            ExitCode::from(f.code)
        }
    }
}

fn parse_defines(defs: &[String]) -> Result<Vec<(String, String)>, Failure> {
    defs.iter()
        .map(|d| match d.split_once('=') {
            Some((k, v)) if !k.is_empty() => Ok((k.to_string(), v.to_string())),
            _ => Err(bad_input(format!(
                "error: -D expects NAME=VALUE, got '{d}'"
            ))),
        })
        .collect()
}

fn load(scene: &Path, a: &SceneArgs, quiet: bool) -> Result<bslc_core::LoadedScene, Failure> {
    let params = parse_defines(&a.define)?;
    let resolution = match &a.res {
        None => None,
        Some(r) => {
            let parsed = r.split_once('x').and_then(|(w, h)| {
                Some((w.trim().parse::<u32>().ok()?, h.trim().parse::<u32>().ok()?))
            });
            match parsed {
                Some((w, h)) if w > 0 && h > 0 && w <= 65536 && h <= 65536 => Some((w, h)),
                _ => {
                    return Err(bad_input(format!(
                        "error: --res expects WIDTHxHEIGHT with positive sizes, got '{r}'"
                    )))
                }
            }
        }
    };
    let loaded = build_scene(
        scene,
        &params,
        &BuildOptions {
            strict: a.strict,
            resolution,
        },
    )
    .map_err(|e| bad_input(e.message))?;
    if !quiet {
        for w in &loaded.warnings {
            eprintln!("{}", w.trim_end());
        }
    }
    Ok(loaded)
}

/// Fails early (before rendering) if the output cannot be written.
fn check_output(path: &Path) -> Result<(), Failure> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    if !matches!(ext.as_deref(), Some("exr" | "png" | "pfm")) {
        return Err(bad_input(format!(
            "error: output '{}': unsupported extension (use .exr, .png or .pfm)",
            path.display()
        )));
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(bad_input(format!(
            "error: output '{}': directory '{}' does not exist",
            path.display(),
            dir.display()
        )));
    }
    // Probe writability with a temporary file (removed at once).
    let probe = dir.join(format!(".bslc-probe-{}", std::process::id()));
    match std::fs::File::create(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(bad_input(format!(
            "error: output '{}' is not writable: {e}",
            path.display()
        ))),
    }
}

/// Render options in canonical form, keyed by clap argument id: what a checkpoint records and a
/// resume compares. `""` stands for an absent option or an unset flag.
fn canonical_options(a: &RenderArgs) -> Vec<(&'static str, String)> {
    fn opt<T: ToString>(v: &Option<T>) -> String {
        v.as_ref().map(|x| x.to_string()).unwrap_or_default()
    }
    fn flag(b: bool) -> String {
        if b {
            "true".into()
        } else {
            String::new()
        }
    }
    let scene = a
        .scene_file
        .as_deref()
        .map(|p| checkpoint::absolute(p).display().to_string())
        .unwrap_or_default();
    vec![
        ("scene_file", scene),
        ("define", a.scene.define.join("\n")),
        ("strict", flag(a.scene.strict)),
        ("res", opt(&a.scene.res)),
        ("integrator", opt(&a.integrator)),
        ("spp", opt(&a.spp)),
        ("time", opt(&a.time)),
        ("seed", a.seed.to_string()),
        ("max_depth", opt(&a.max_depth)),
        ("aovs", flag(a.aovs)),
        ("cull_c", opt(&a.cull_c)),
        ("cull_c_rel", opt(&a.cull_c_rel)),
        ("alpha_max", opt(&a.alpha_max)),
        ("light_alpha_min", opt(&a.light_alpha_min)),
        ("cull_rng", opt(&a.cull_rng)),
        ("no_culling", flag(a.no_culling)),
        ("cull_isotropic", flag(a.cull_isotropic)),
        ("technique", opt(&a.technique)),
        ("light_paths", opt(&a.light_paths)),
        ("radius", opt(&a.radius)),
        ("radius_pixels", opt(&a.radius_pixels)),
        ("radius_factor", opt(&a.radius_factor)),
        ("radius_alpha", opt(&a.radius_alpha)),
        ("vcm_mode", opt(&a.vcm_mode)),
        ("output", a.output.display().to_string()),
        ("exposure", a.exposure.to_string()),
        ("variance", flag(a.variance)),
    ]
}

/// Options a resume may change: the total budget and how the result is written.
const RESUMABLE_CHANGES: &[&str] = &["spp", "time", "output", "exposure", "variance"];

/// The command line of a checkpoint's options (the inverse of [`canonical_options`]).
fn options_to_argv(options: &[(String, String)]) -> Vec<String> {
    let mut argv = vec!["bslc".to_string(), "render".to_string()];
    for (id, v) in options {
        if v.is_empty() {
            continue;
        }
        match id.as_str() {
            "scene_file" => argv.push(v.clone()),
            "define" => {
                for d in v.split('\n') {
                    argv.push("-D".into());
                    argv.push(d.to_string());
                }
            }
            "strict" | "aovs" | "no_culling" | "cull_isotropic" | "variance" => {
                argv.push(format!("--{}", id.replace('_', "-")))
            }
            _ => {
                // `=` keeps values that start with '-' (a negative exposure) attached.
                argv.push(format!("--{}={v}", id.replace('_', "-")));
            }
        }
    }
    argv
}

/// The arguments of `bslc render --resume FILE ...`: the checkpoint's options, with the budget and
/// output options the command gives; any other option given must match the checkpoint.
fn resume_args(
    current: RenderArgs,
    matches: &clap::ArgMatches,
    ckpt: &checkpoint::Checkpoint,
    ckpt_path: &Path,
) -> Result<RenderArgs, Failure> {
    let saved_argv = options_to_argv(&ckpt.options);
    let saved = match Cli::try_parse_from(&saved_argv) {
        Ok(Cli {
            command: Command::Render(r),
        }) => *r,
        _ => {
            return Err(bad_input(format!(
                "error: checkpoint '{}': its options do not parse: {}",
                ckpt_path.display(),
                saved_argv.join(" ")
            )))
        }
    };
    let given = |id: &str| {
        matches!(
            matches.value_source(id),
            Some(clap::parser::ValueSource::CommandLine)
        )
    };
    let now = canonical_options(&current);
    for (id, value) in &now {
        if !given(id) || RESUMABLE_CHANGES.contains(id) {
            continue;
        }
        let old = ckpt.option(id).unwrap_or("");
        if old != value {
            let show = |v: &str| {
                if v.is_empty() {
                    "(not set)".to_string()
                } else {
                    format!("'{}'", v.replace('\n', " "))
                }
            };
            let name = if *id == "scene_file" {
                "the scene file".to_string()
            } else if *id == "define" {
                "-D".to_string()
            } else {
                format!("--{}", id.replace('_', "-"))
            };
            return Err(bad_input(format!(
                "error: cannot resume '{}': {name} differs: the checkpoint has {}, this command gives {}",
                ckpt_path.display(),
                show(old),
                show(value)
            )));
        }
    }
    let mut a = saved;
    if given("spp") || given("time") {
        a.spp = current.spp;
        a.time = current.time;
    }
    if given("output") {
        a.output = current.output;
    }
    if given("exposure") {
        a.exposure = current.exposure;
    }
    a.variance |= current.variance;
    a.threads = current.threads;
    a.quiet = current.quiet;
    a.checkpoint_every = current.checkpoint_every;
    a.max_memory = current.max_memory;
    a.checkpoint = Some(
        current
            .checkpoint
            .unwrap_or_else(|| ckpt_path.to_path_buf()),
    );
    a.resume = current.resume;
    Ok(a)
}

/// SIGINT / SIGTERM handling: the first signal sets `cancel` (the render abandons its pass and
/// the image is written), a second one exits at once with the signal's code without writing.
struct Interrupts {
    cancel: Arc<AtomicBool>,
    /// The first signal's exit code (130 SIGINT, 143 SIGTERM), 0 while none came.
    code: Arc<AtomicUsize>,
}

fn install_interrupts() -> Result<Interrupts, Failure> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let cancel = Arc::new(AtomicBool::new(false));
    let code = Arc::new(AtomicUsize::new(0));
    let fail = |e: std::io::Error| Failure {
        code: 1,
        message: format!("error: cannot install signal handlers: {e}"),
    };
    for (sig, exit) in [(SIGINT, 130usize), (SIGTERM, 143)] {
        // Registered first, so it sees the flag as the previous signal left it: set = second.
        signal_hook::flag::register_conditional_shutdown(sig, exit as i32, Arc::clone(&cancel))
            .map_err(fail)?;
        // The code is stored before the flag is set, so whoever sees the flag sees a code.
        let c = Arc::clone(&code);
        // SAFETY: the action only does an atomic compare-exchange, which is async-signal-safe.
        unsafe {
            signal_hook::low_level::register(sig, move || {
                let _ = c.compare_exchange(0, exit, Ordering::SeqCst, Ordering::SeqCst);
            })
        }
        .map_err(fail)?;
        signal_hook::flag::register(sig, Arc::clone(&cancel)).map_err(fail)?;
    }
    Ok(Interrupts { cancel, code })
}

fn signal_name(code: usize) -> &'static str {
    if code == 143 {
        "SIGTERM"
    } else {
        "SIGINT"
    }
}

fn render(a: RenderArgs, matches: &clap::ArgMatches) -> Result<(), Failure> {
    let rss_start = memory::current_rss();
    // Handlers first: an interrupt while the scene loads must not kill the process either.
    let interrupts = install_interrupts()?;
    let (a, resumed) = match a.resume.clone() {
        Some(path) => {
            let ckpt = checkpoint::Checkpoint::read(&path)
                .map_err(|e| bad_input(format!("error: {e}")))?;
            (resume_args(a, matches, &ckpt, &path)?, Some(ckpt))
        }
        None => (a, None),
    };
    let scene_file = a
        .scene_file
        .clone()
        .ok_or_else(|| bad_input("error: no scene file given"))?;
    check_output(&a.output)?;
    if let Some(c) = &a.checkpoint {
        if c.extension().is_some_and(|e| {
            matches!(
                e.to_ascii_lowercase().to_str(),
                Some("exr" | "png" | "pfm" | "xml")
            )
        }) {
            return Err(bad_input(format!(
                "error: --checkpoint '{}' looks like an image or a scene; use another name (e.g. render.bslck)",
                c.display()
            )));
        }
    }
    if !(a.checkpoint_every > 0.0 && a.checkpoint_every.is_finite()) {
        return Err(bad_input(
            "error: --checkpoint-every must be a positive number of seconds",
        ));
    }
    if let Some(t) = a.threads {
        if t == 0 {
            return Err(bad_input("error: --threads must be at least 1"));
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .map_err(|e| Failure {
                code: 1,
                message: format!("error: cannot start threads: {e}"),
            })?;
    }
    if let Some(0) = a.spp {
        return Err(bad_input("error: --spp must be at least 1"));
    }
    if let Some(t) = a.time {
        if !(t > 0.0 && t.is_finite()) {
            return Err(bad_input(
                "error: --time must be a positive number of seconds",
            ));
        }
    }
    let max_memory = match &a.max_memory {
        Some(s) => Some(
            memory::parse_size(s).map_err(|e| bad_input(format!("error: --max-memory: {e}")))?,
        ),
        None => None,
    };
    let loaded = load(&scene_file, &a.scene, a.quiet)?;
    let files = checkpoint::scene_files(&loaded.desc);
    if let (Some(ckpt), Some(path)) = (&resumed, &a.resume) {
        if let Some(d) = checkpoint::file_difference(&ckpt.files, &files) {
            return Err(bad_input(format!(
                "error: cannot resume '{}': {d}",
                path.display()
            )));
        }
    }
    let overrides = IntegratorOverrides {
        type_name: a.integrator.clone(),
        max_depth: a.max_depth,
        aovs: a.aovs,
        cull: CullOverrides {
            c: a.cull_c,
            c_rel: a.cull_c_rel,
            alpha_max: a.alpha_max,
            light_alpha_min: a.light_alpha_min,
            rng: a.cull_rng.clone(),
            culling: a.no_culling.then_some(false),
            anisotropic: a.cull_isotropic.then_some(false),
            technique: a.technique.clone(),
        },
        merge: MergeOverrides {
            radius: a.radius,
            radius_pixels: a.radius_pixels,
            radius_factor: a.radius_factor,
            radius_alpha: a.radius_alpha,
            mode: a.vcm_mode.clone(),
        },
    };
    let (mut integrator, warnings) = create_integrator(&loaded.desc, loaded.integrator, &overrides)
        .map_err(|d| bad_input(d.render(&loaded.desc.sources)))?;
    if !a.quiet {
        for w in warnings {
            eprintln!("{}", w.render(&loaded.desc.sources).trim_end());
        }
    }
    let scene = &loaded.scene;
    if let Some(n) = a.light_paths {
        if !integrator.set_light_paths(n) {
            return Err(bad_input(format!(
                "error: --light-paths applies to lvcbpt, bslc, vcm and bslcvcm, not to {}",
                integrator.name()
            )));
        }
    }
    let mut estimate =
        bslc_core::memory::estimate(scene, &integrator, a.seed, a.checkpoint.is_some());
    if let Some(b) = rss_start {
        estimate.add("program (measured at start)", b);
    }
    // Loading may have peaked higher than the render will (parse buffers, BVH build).
    let estimated_peak = estimate.total().max(memory::peak_rss().unwrap_or(0));
    let limit = match max_memory {
        Some(m) => Some((m, "--max-memory")),
        None => {
            memory::default_limit().map(|m| (m, "the default limit (90 % of the available memory)"))
        }
    };
    if let Some((limit, what)) = limit {
        if estimated_peak > limit {
            let lvc_default = a.light_paths.is_none() && estimate.light_paths == estimate.pixels;
            return Err(bad_input(format!(
                "error: the render needs about {} of memory, more than {what} of {}\n{}",
                memory::show(estimated_peak),
                memory::show(limit),
                memory::report(
                    &estimate,
                    limit,
                    (scene.camera.width, scene.camera.height),
                    lvc_default
                )
            )));
        }
    }
    // The film to continue and where it stands.
    let (mut film, mut next_pass, elapsed_before, mut non_finite) = match resumed {
        Some(c) => {
            let f = &c.film;
            let (w, h) = (scene.camera.width, scene.camera.height);
            if f.width != w
                || f.height != h
                || f.filter != scene.filter
                || f.aov_names != integrator.aov_names()
            {
                return Err(bad_input(format!(
                    "error: cannot resume: the checkpoint's film ({}x{}, {:?}, AOVs {:?}) does not match this render ({w}x{h}, {:?}, AOVs {:?})",
                    f.width, f.height, f.filter, f.aov_names, scene.filter, integrator.aov_names()
                )));
            }
            if c.seed != a.seed {
                return Err(bad_input(
                    "error: cannot resume: the checkpoint's seed differs",
                ));
            }
            (Some(c.film), c.next_pass, c.elapsed, c.non_finite)
        }
        None => (None, 0, 0.0, NonFinite::default()),
    };
    // Total budget of the render, counted from its first pass.
    let total_passes = match (a.spp, a.time) {
        (_, Some(_)) => None,
        (Some(n), None) => Some(n),
        (None, None) => Some(scene.spp),
    };
    let time_total = a.time.map(Duration::from_secs_f64);
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        let (len, template) = match (total_passes, time_total) {
            (Some(n), _) => (
                n as u64,
                "{elapsed_precise} [{bar:40}] {pos}/{len} spp  {msg}  ETA {eta}",
            ),
            (None, Some(t)) => (t.as_millis() as u64, "{elapsed_precise} [{bar:40}] {msg}"),
            (None, None) => (0, "{elapsed_precise} {msg}"),
        };
        let b = ProgressBar::new(len);
        b.set_style(
            ProgressStyle::with_template(template)
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        if next_pass > 0 {
            b.set_position(next_pass as u64);
            eprintln!("resuming at {next_pass} spp ({elapsed_before:.1} s rendered before)");
        }
        b
    };
    // Tell the user at once that the signal was seen (the pass in flight may take a moment).
    let watcher_stop = Arc::new(AtomicBool::new(false));
    let watcher = {
        let (bar, cancel, code, stop) = (
            bar.clone(),
            Arc::clone(&interrupts.cancel),
            Arc::clone(&interrupts.code),
            Arc::clone(&watcher_stop),
        );
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                if cancel.load(Ordering::Relaxed) {
                    bar.set_message(format!(
                        "{}: finishing, then writing the image (again to quit at once, no image)",
                        signal_name(code.load(Ordering::SeqCst))
                    ));
                    break;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        })
    };
    let ckpt_options: Vec<(String, String)> = canonical_options(&a)
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
    let start = Instant::now();
    let mut statistics = Vec::new();
    let mut interrupted = false;
    loop {
        let elapsed_total = elapsed_before + start.elapsed().as_secs_f64();
        // What is left of the whole render's budget.
        let (left_passes, left_time) = match (total_passes, time_total) {
            (Some(n), _) => (Some(n.saturating_sub(next_pass)), None),
            (None, Some(t)) => (None, Some((t.as_secs_f64() - elapsed_total).max(0.0))),
            (None, None) => (Some(0), None),
        };
        // A time budget renders at least one pass, unless a resumed render already has some.
        let time_used = left_time.is_some_and(|t| t <= 0.0) && next_pass > 0;
        if left_passes == Some(0) || time_used {
            break;
        }
        let budget = match (&a.checkpoint, left_passes, left_time) {
            (None, Some(n), _) => Budget::Samples(n),
            (None, None, Some(t)) => Budget::Time(Duration::from_secs_f64(t), None),
            (Some(_), n, t) => Budget::Time(
                Duration::from_secs_f64(t.unwrap_or(f64::INFINITY).min(a.checkpoint_every)),
                n,
            ),
            (None, None, None) => break,
        };
        let run_start = start.elapsed();
        let out = integrator.render_with(
            scene,
            budget,
            a.seed,
            RenderControl {
                first_pass: next_pass,
                film: film.take(),
                cancel: Some(&interrupts.cancel),
            },
            |p: &Progress| {
                let secs = (run_start + p.elapsed).as_secs_f64().max(1e-9);
                let rays = bslc_core::integrator::rays_traced();
                if !interrupts.cancel.load(Ordering::Relaxed) {
                    bar.set_message(format!(
                        "{} spp  {:.2} Mrays/s",
                        p.passes_done,
                        rays as f64 / secs / 1e6
                    ));
                }
                match time_total {
                    Some(t) => bar.set_position(
                        ((elapsed_before + secs) * 1e3).min(t.as_millis() as f64) as u64,
                    ),
                    None => bar.set_position(p.passes_done as u64),
                }
            },
        );
        next_pass = out.next_pass;
        non_finite.merge(&out.non_finite);
        statistics = out.statistics;
        interrupted = out.interrupted;
        let film_now = out.film;
        if let Some(path) = &a.checkpoint {
            let c = checkpoint::Checkpoint {
                options: ckpt_options.clone(),
                files: files.clone(),
                seed: a.seed,
                next_pass,
                elapsed: elapsed_before + start.elapsed().as_secs_f64(),
                non_finite,
                film: film_now,
            };
            if let Err(e) = c.write(path) {
                bar.println(format!("warning: {e}"));
            }
            film = Some(c.film);
        } else {
            film = Some(film_now);
        }
        if interrupted {
            break;
        }
    }
    watcher_stop.store(true, Ordering::Relaxed);
    let _ = watcher.join();
    let film = match film {
        Some(f) => f,
        None => bslc_core::film::Film::new(
            scene.camera.width,
            scene.camera.height,
            scene.filter,
            integrator.aov_names(),
        ),
    };
    let elapsed = elapsed_before + start.elapsed().as_secs_f64();
    let signal = signal_name(interrupts.code.load(Ordering::SeqCst));
    if interrupted {
        bar.abandon_with_message(format!(
            "{signal}: stopped after {} spp{}",
            film.passes,
            if film.passes > 0 {
                "; writing the image"
            } else {
                ""
            }
        ));
    } else {
        bar.finish_and_clear();
    }
    // Whole-render statistics: the non-finite line counts every pass, resumed ones included.
    for (k, v) in statistics.iter_mut() {
        if k == NON_FINITE_KEY {
            *v = non_finite.summary();
        }
    }
    let exit = |interrupted: bool| -> Result<(), Failure> {
        if interrupted {
            Err(Failure {
                code: interrupts.code.load(Ordering::SeqCst).clamp(1, 255) as u8,
                message: String::new(),
            })
        } else {
            Ok(())
        }
    };
    if film.passes == 0 {
        // Nothing rendered yet: an all-black image would only clobber a previous output.
        if !a.quiet {
            eprintln!(
                "{signal}: interrupted before the first pass finished; no image written{}",
                a.checkpoint
                    .as_ref()
                    .map(|c| format!(" (checkpoint: {})", c.display()))
                    .unwrap_or_default()
            );
        }
        return exit(interrupted);
    }
    let image = bslc_core::output::film_image(&film, a.variance);
    let mut meta = bslc_core::output::render_metadata(
        integrator.name(),
        film.passes,
        Duration::from_secs_f64(elapsed),
        a.seed,
        &scene_file.display().to_string(),
    );
    if interrupted {
        meta.push((
            "interrupted".to_string(),
            format!("{signal} after {} spp", film.passes),
        ));
    }
    if let Some(ms) = std::env::var("BSLC_TEST_DELAY_BEFORE_WRITE_MS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
    {
        // Test hook (tests/long_renders.rs): holds the process between the end of the render and
        // the image write, so that a second signal there is tested deterministically.
        std::thread::sleep(Duration::from_millis(ms));
    }
    bslc_imageio::write_image(&a.output, &image, &meta, a.exposure)
        .map_err(|e| bad_input(format!("error: cannot write '{}': {e}", a.output.display())))?;
    if !a.quiet {
        eprintln!(
            "{} {} spp with {} in {:.2} s -> {}",
            if interrupted {
                format!("interrupted by {signal}:")
            } else {
                "rendered".to_string()
            },
            film.passes,
            integrator.name(),
            elapsed,
            a.output.display()
        );
        if let Some(c) = &a.checkpoint {
            eprintln!("  checkpoint: {} (resume with --resume)", c.display());
        }
        eprintln!(
            "  memory: estimated peak {}, measured peak {}",
            memory::show(estimated_peak),
            memory::peak_rss()
                .map(memory::show)
                .unwrap_or_else(|| "unknown".into())
        );
        for (k, v) in &statistics {
            eprintln!("  {k}: {v}");
        }
    }
    exit(interrupted)
}

fn info(a: InfoArgs) -> Result<(), Failure> {
    let loaded = load(&a.scene_file, &a.scene, false)?;
    let s = &loaded.scene;
    let tris: usize = s
        .shapes
        .iter()
        .map(|sh| match &sh.geometry {
            bslc_core::scene::ShapeGeometry::Mesh(m) => m.triangles.len(),
            _ => 0,
        })
        .sum();
    let spheres = s
        .shapes
        .iter()
        .filter(|sh| matches!(sh.geometry, bslc_core::scene::ShapeGeometry::Sphere { .. }))
        .count();
    println!("scene: {}", a.scene_file.display());
    println!(
        "resolution: {}x{}  spp: {}  filter: {:?}",
        s.camera.width, s.camera.height, s.spp, s.filter
    );
    println!(
        "shapes: {} ({} triangles, {} spheres)",
        s.shapes.len(),
        tris,
        spheres
    );
    println!("materials: {}", s.materials.len());
    for m in &s.materials {
        println!(
            "  {}: {}{}",
            m.name,
            m.type_name,
            if m.twosided { " (twosided)" } else { "" }
        );
    }
    println!("emitters: {}", s.lights.len());
    for l in &s.lights {
        println!(
            "  {}{}",
            l.type_name,
            l.shape
                .map(|i| format!(" on {}", s.shapes[i as usize].name))
                .unwrap_or_default()
        );
    }
    if let Some(i) = loaded.integrator {
        println!("integrator: {}", loaded.desc.object(i).type_name);
    }
    Ok(())
}
