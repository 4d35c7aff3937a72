//! The `bslc` command line: `render` a Mitsuba 3 scene to EXR/PNG/PFM, print `info` about it, or
//! `compare` images against a reference (relMSE and friends, see [`compare`]).
//!
//! Exit codes: 0 success, 2 bad input (scene errors, invalid arguments, unwritable output), 1 any
//! other failure. Output images are written atomically, so a failed run never truncates an
//! existing good image.

mod compare;

use bslc_core::integrator::factory::{create_integrator, CullOverrides, IntegratorOverrides};
use bslc_core::integrator::{Budget, Progress};
use bslc_core::{build_scene, BuildOptions};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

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
    Render(RenderArgs),
    /// Print what a scene contains (after loading and validation).
    Info(InfoArgs),
    /// Compare images against a reference: MSE, relMSE, robust relMSE, mean ratios.
    Compare(compare::CompareArgs),
}

#[derive(Args)]
struct SceneArgs {
    /// Mitsuba 3 XML scene file.
    scene: PathBuf,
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
    #[command(flatten)]
    scene: SceneArgs,
    /// Output image (.exr, .png or .pfm).
    #[arg(short, long, default_value = "out.exr")]
    output: PathBuf,
    /// Integrator, overriding the scene's (ao, normals, path, bdpt, lvcbpt, bslc).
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
    /// bslc: the C of the culling probability P = min(C·q/d², 1), scene units² (XML `c`).
    #[arg(long = "cull-c", value_name = "C", help_heading = "Culling (bslc)")]
    cull_c: Option<f64>,
    /// bslc: largest GGX α of a culling-eligible (glossy) eye vertex (XML `alpha_max`).
    #[arg(long, value_name = "ALPHA", help_heading = "Culling (bslc)")]
    alpha_max: Option<f64>,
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
    /// bslc: techniques in the image: mis (default), cull_only, regular_cull_class,
    /// regular_cull_class_all (the last three estimate the same image; XML `technique`).
    #[arg(long, value_name = "T", help_heading = "Culling (bslc)")]
    technique: Option<String>,
}

#[derive(Args)]
struct InfoArgs {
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
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(a) => render(a),
        Command::Info(a) => info(a),
        Command::Compare(a) => compare::compare(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("{}", f.message.trim_end());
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

fn load(a: &SceneArgs, quiet: bool) -> Result<bslc_core::LoadedScene, Failure> {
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
        &a.scene,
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

fn render(a: RenderArgs) -> Result<(), Failure> {
    check_output(&a.output)?;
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
    let loaded = load(&a.scene, a.quiet)?;
    let overrides = IntegratorOverrides {
        type_name: a.integrator.clone(),
        max_depth: a.max_depth,
        aovs: a.aovs,
        cull: CullOverrides {
            c: a.cull_c,
            alpha_max: a.alpha_max,
            rng: a.cull_rng.clone(),
            culling: a.no_culling.then_some(false),
            technique: a.technique.clone(),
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
    let budget = match (a.spp, a.time) {
        (_, Some(t)) => Budget::Time(Duration::from_secs_f64(t), None),
        (Some(n), None) => Budget::Samples(n),
        (None, None) => Budget::Samples(scene.spp),
    };
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        let (len, template) = match budget {
            Budget::Samples(n) => (
                n as u64,
                "{elapsed_precise} [{bar:40}] {pos}/{len} spp  {msg}  ETA {eta}",
            ),
            Budget::Time(t, _) => (t.as_millis() as u64, "{elapsed_precise} [{bar:40}] {msg}"),
        };
        let b = ProgressBar::new(len);
        b.set_style(
            ProgressStyle::with_template(template)
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        b
    };
    let out = integrator.render(scene, budget, a.seed, |p: &Progress| {
        let secs = p.elapsed.as_secs_f64().max(1e-9);
        let rays = bslc_core::integrator::rays_traced();
        let msg = format!(
            "{} spp  {:.2} Mrays/s",
            p.passes_done,
            rays as f64 / secs / 1e6
        );
        match p.time_budget {
            Some(t) => bar.set_position((p.elapsed.as_millis() as u64).min(t.as_millis() as u64)),
            None => bar.set_position(p.passes_done as u64),
        }
        bar.set_message(msg);
    });
    bar.finish_and_clear();
    let image = bslc_core::output::film_image(&out.film, a.variance);
    let meta = bslc_core::output::render_metadata(
        integrator.name(),
        out.passes,
        out.elapsed,
        a.seed,
        &a.scene.scene.display().to_string(),
    );
    bslc_imageio::write_image(&a.output, &image, &meta, a.exposure)
        .map_err(|e| bad_input(format!("error: cannot write '{}': {e}", a.output.display())))?;
    if !a.quiet {
        eprintln!(
            "rendered {} spp with {} in {:.2} s -> {}",
            out.passes,
            integrator.name(),
            out.elapsed.as_secs_f64(),
            a.output.display()
        );
        for (k, v) in &out.statistics {
            eprintln!("  {k}: {v}");
        }
    }
    Ok(())
}

fn info(a: InfoArgs) -> Result<(), Failure> {
    let loaded = load(&a.scene, false)?;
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
    println!("scene: {}", a.scene.scene.display());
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
