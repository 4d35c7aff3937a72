//! Creates integrators by name from the scene's `<integrator>` node and command-line overrides,
//! and renders with whichever was chosen (enum dispatch over the concrete integrator types).

use super::ao::{AoIntegrator, AoMode};
use super::bdpt::bslc::{parse_rng, BslcOptions, CullHook};
use super::bdpt::lvc::Techniques;
use super::bdpt::{BdptIntegrator, BdptSettings, BslcIntegrator, LvcBptIntegrator, NoExtra};
use super::path::PathIntegrator;
use super::{render_with, Budget, Progress, RenderControl, RenderOutput};
use crate::scene::Scene;
use bslc_scene::{Diagnostic, ObjectId, Props, SceneDesc};

/// The integrators that can be instantiated.
pub enum AnyIntegrator {
    Ao(AoIntegrator),
    Path(PathIntegrator),
    Bdpt(BdptIntegrator),
    Lvc(LvcBptIntegrator<NoExtra>),
    Bslc(Box<BslcIntegrator>),
}

/// Command-line / API overrides of integrator settings.
#[derive(Clone, Debug, Default)]
pub struct IntegratorOverrides {
    /// Replaces the scene's integrator type.
    pub type_name: Option<String>,
    pub max_depth: Option<i64>,
    /// Write AOV channels where the integrator supports them.
    pub aovs: bool,
    /// Culling options of `bslc` (command line), applied over the XML properties.
    pub cull: CullOverrides,
}

/// Command-line values of `bslc`'s options (`None`: keep the XML value or the default). Strings
/// are parsed and checked like the XML properties of the same name.
#[derive(Clone, Debug, Default)]
pub struct CullOverrides {
    pub c: Option<f64>,
    pub alpha_max: Option<f64>,
    pub rng: Option<String>,
    pub culling: Option<bool>,
    pub technique: Option<String>,
}

impl CullOverrides {
    /// Whether any option is set.
    pub fn any(&self) -> bool {
        self.c.is_some()
            || self.alpha_max.is_some()
            || self.rng.is_some()
            || self.culling.is_some()
            || self.technique.is_some()
    }
}

/// Builds the integrator. Unknown names give an error naming the available ones; properties of
/// the XML node that the integrator does not read are returned as warnings.
pub fn create_integrator(
    desc: &SceneDesc,
    node: Option<ObjectId>,
    overrides: &IntegratorOverrides,
) -> Result<(AnyIntegrator, Vec<Diagnostic>), Diagnostic> {
    // Mitsuba's `moment` wraps the integrator that does the work: bslc always records per-pixel
    // moments, so the wrapper is transparent.
    let mut node = node;
    while let Some(n) = node {
        let o = desc.object(n);
        if o.type_name != "moment" {
            break;
        }
        let p = Props::new(desc, n);
        let inner = p.children_of_class(bslc_scene::PluginClass::Integrator);
        node = inner.first().copied();
        if node.is_none() {
            return Err(Diagnostic::error(
                "moment: needs a nested integrator",
                Some(o.span),
            ));
        }
    }
    let xml_type = node.map(|n| desc.object(n).type_name.clone());
    let name = overrides
        .type_name
        .clone()
        .or(xml_type.clone())
        .unwrap_or_else(|| "path".to_string());
    // The scene's integrator properties apply to the integrator being built even when
    // `--integrator` changes the type: the settings every Mitsuba integrator shares (max_depth,
    // rr_depth, hide_emitters) and any other property the new type also reads carry over, so that
    // switching the estimator never silently changes the light transport being estimated (a
    // dropped max_depth would become unbounded). Properties only the old type knows are reported
    // in one warning below.
    let replaced = xml_type.as_deref().filter(|t| *t != name.as_str());
    let props = node.map(|n| Props::new(desc, n));
    if name != "bslc" && overrides.cull.any() {
        return Err(Diagnostic::error(
            format!("culling options (c, alpha_max, rng, culling, technique) apply to the bslc integrator only, not '{name}'"),
            None,
        ));
    }
    let mut warnings = Vec::new();
    let integrator = match name.as_str() {
        "ao" | "normals" => {
            let (samples, dist) = match &props {
                Some(p) => (
                    p.int_or("shading_samples", 1)?,
                    p.float_or("max_distance", f64::INFINITY)?,
                ),
                None => (1, f64::INFINITY),
            };
            if samples <= 0 {
                return Err(Diagnostic::error(
                    "shading_samples must be positive",
                    props
                        .as_ref()
                        .and_then(|p| p.property("shading_samples").map(|x| x.value_span)),
                ));
            }
            AnyIntegrator::Ao(AoIntegrator {
                mode: if name == "ao" {
                    AoMode::AmbientOcclusion
                } else {
                    AoMode::Normals
                },
                shading_samples: samples as u32,
                max_distance: dist as f32,
            })
        }
        // `direct` and `ptracer` have the same expectation as `path` limited to the same depth
        // (direct: max_depth 2); bslc renders them with its path tracer.
        "path" | "direct" | "ptracer" => {
            let mut pt = PathIntegrator::default();
            if name == "direct" {
                pt.max_depth = 2;
                if let Some(p) = &props {
                    let _ = p.int("emitter_samples")?;
                    let _ = p.int("bsdf_samples")?;
                    let _ = p.int("shading_samples")?;
                    pt.hide_emitters = p.bool_or("hide_emitters", false)?;
                }
            } else if let Some(p) = &props {
                if name == "ptracer" {
                    let _ = p.int("samples_per_pass")?;
                }
                pt.max_depth = p.int_or("max_depth", -1)? as i32;
                pt.rr_depth = p.int_or("rr_depth", 5)? as i32;
                pt.hide_emitters = p.bool_or("hide_emitters", false)?;
            }
            if let Some(d) = overrides.max_depth {
                pt.max_depth = d as i32;
            }
            if pt.max_depth < -1 {
                return Err(Diagnostic::error(
                    "max_depth must be -1 (unbounded) or >= 0",
                    props
                        .as_ref()
                        .and_then(|p| p.property("max_depth").map(|x| x.value_span)),
                ));
            }
            if pt.rr_depth <= 0 {
                return Err(Diagnostic::error(
                    "rr_depth must be positive",
                    props
                        .as_ref()
                        .and_then(|p| p.property("rr_depth").map(|x| x.value_span)),
                ));
            }
            pt.aovs = overrides.aovs;
            AnyIntegrator::Path(pt)
        }
        "bdpt" | "lvcbpt" | "bslc" => {
            let set = bdpt_settings(props.as_ref(), overrides)?;
            if name == "bdpt" {
                AnyIntegrator::Bdpt(BdptIntegrator::new(set))
            } else {
                let (lp, nc) = match &props {
                    Some(p) => (p.int_or("light_paths", 0)?, p.int_or("connections", 0)?),
                    None => (0, 0),
                };
                if !(0..=u32::MAX as i64).contains(&lp) || !(0..=1 << 20).contains(&nc) {
                    return Err(Diagnostic::error(
                        "lvcbpt: light_paths and connections must be >= 0 (0 = automatic)",
                        props
                            .as_ref()
                            .and_then(|p| p.property("light_paths").map(|x| x.value_span)),
                    ));
                }
                if name == "bslc" {
                    let opts = bslc_options(props.as_ref(), overrides)?;
                    if opts.rng == bslc_cull::RandomVariant::NonStratifiedF32 {
                        let w = super::bdpt::bslc::F32_RNG_WARNING;
                        warnings.push(Diagnostic::warning(w, None));
                    }
                    let mut lvc =
                        LvcBptIntegrator::new(set, lp as u32, nc as u32, CullHook::new(opts));
                    lvc.techniques = bslc_techniques(props.as_ref(), overrides)?;
                    AnyIntegrator::Bslc(Box::new(BslcIntegrator::new(lvc)))
                } else {
                    AnyIntegrator::Lvc(LvcBptIntegrator::new(set, lp as u32, nc as u32, NoExtra))
                }
            }
        }
        other => {
            let span = node.map(|n| desc.object(n).type_span);
            return Err(Diagnostic::error(
                format!("unsupported: integrator '{other}' (available in this build: ao, normals, path, bdpt, lvcbpt, bslc; direct and ptracer run as path)"),
                span.filter(|_| overrides.type_name.is_none()),
            ));
        }
    };
    if let Some(p) = &props {
        // max_depth belongs to every Mitsuba integrator; read it so it is not reported unused.
        let _ = p.int("max_depth")?;
        let _ = p.bool("hide_emitters")?;
        let unused = p.unused();
        match replaced {
            Some(old) if !unused.is_empty() => {
                let names = p.unused_names().join(", ");
                warnings.push(Diagnostic::warning(
                    format!("--integrator {name} replaces the scene's '{old}' integrator; its properties not used by {name}: {names}"),
                    node.map(|n| desc.object(n).type_span),
                ));
            }
            _ => warnings.extend(unused),
        }
    }
    let _ = overrides.max_depth;
    Ok((integrator, warnings))
}

impl AnyIntegrator {
    /// Sets N_L, the light paths per pass, of the cache-based integrators (`lvcbpt`, `bslc`;
    /// 0: the pixel count). Returns false (and changes nothing) for the others.
    pub fn set_light_paths(&mut self, n: u32) -> bool {
        match self {
            AnyIntegrator::Lvc(i) => i.light_paths = n,
            AnyIntegrator::Bslc(b) => b.inner.light_paths = n,
            _ => return false,
        }
        true
    }

    pub fn name(&self) -> &'static str {
        use super::Integrator;
        match self {
            AnyIntegrator::Ao(i) => i.name(),
            AnyIntegrator::Path(i) => i.name(),
            AnyIntegrator::Bdpt(i) => i.name(),
            AnyIntegrator::Lvc(i) => i.name(),
            AnyIntegrator::Bslc(i) => i.name(),
        }
    }

    /// AOV channel names of the integrator.
    pub fn aov_names(&self) -> Vec<String> {
        use super::Integrator;
        match self {
            AnyIntegrator::Ao(i) => i.aov_names(),
            AnyIntegrator::Path(i) => i.aov_names(),
            AnyIntegrator::Bdpt(i) => i.aov_names(),
            AnyIntegrator::Lvc(i) => i.aov_names(),
            AnyIntegrator::Bslc(i) => i.aov_names(),
        }
    }

    /// Renders with the chosen integrator.
    pub fn render(
        &mut self,
        scene: &Scene,
        budget: Budget,
        seed: u64,
        progress: impl FnMut(&Progress),
    ) -> RenderOutput {
        self.render_with(scene, budget, seed, RenderControl::default(), progress)
    }

    /// [`render_with`] for whichever integrator this is (resume, pass ranges, interrupts).
    pub fn render_with(
        &mut self,
        scene: &Scene,
        budget: Budget,
        seed: u64,
        control: RenderControl,
        progress: impl FnMut(&Progress),
    ) -> RenderOutput {
        match self {
            AnyIntegrator::Ao(i) => render_with(scene, i, budget, seed, control, progress),
            AnyIntegrator::Path(i) => render_with(scene, i, budget, seed, control, progress),
            AnyIntegrator::Bdpt(i) => render_with(scene, i, budget, seed, control, progress),
            AnyIntegrator::Lvc(i) => render_with(scene, i, budget, seed, control, progress),
            AnyIntegrator::Bslc(i) => {
                render_with(scene, i.as_mut(), budget, seed, control, progress)
            }
        }
    }
}

/// Where an option's value came from: the command line (no span: the message names the option)
/// or an XML property (its value's span).
type Sourced<T> = Option<(T, Option<bslc_scene::Span>)>;

/// Option `name`: the command-line value if given, else the XML property read by `read`, else
/// None. Returns the value with the span to report an invalid value at.
fn cli_or_xml<'a, T>(
    cli: Option<T>,
    props: Option<&Props<'a>>,
    name: &str,
    read: impl FnOnce(&Props<'a>, &str) -> Result<Option<T>, Diagnostic>,
) -> Result<Sourced<T>, Diagnostic> {
    if let Some(v) = cli {
        return Ok(Some((v, None)));
    }
    let Some(p) = props else {
        return Ok(None);
    };
    let span = p.property(name).map(|x| x.value_span);
    Ok(read(p, name)?.map(|v| (v, span)))
}

/// Reads the culling options of `bslc` (see `integrator::bdpt::bslc` docs): XML properties, then
/// the command-line overrides. An error from an override has no span (it names the option).
fn bslc_options(
    props: Option<&Props>,
    ov: &IntegratorOverrides,
) -> Result<BslcOptions, Diagnostic> {
    let mut o = BslcOptions::default();
    let ov = &ov.cull;
    if let Some((c, span)) = cli_or_xml(ov.c, props, "c", |p, n| p.float(n))? {
        if !(c > 0.0 && c.is_finite() && c <= f32::MAX as f64) {
            return Err(Diagnostic::error(
                format!("bslc: c must be a positive finite number, not {c}"),
                span,
            ));
        }
        o.c = c as f32;
    }
    if let Some((a, span)) = cli_or_xml(ov.alpha_max, props, "alpha_max", |p, n| p.float(n))? {
        if !(a > 0.0 && a <= 1.0) {
            return Err(Diagnostic::error(
                format!("bslc: alpha_max must be in (0, 1], not {a}"),
                span,
            ));
        }
        o.alpha_max = a as f32;
    }
    if let Some((r, span)) = cli_or_xml(ov.rng.as_deref(), props, "rng", |p, n| p.string(n))? {
        o.rng = parse_rng(r).ok_or_else(|| {
            Diagnostic::error(
                format!("bslc: rng must be semi_stratified, f32, f64 or precomputed, not '{r}'"),
                span,
            )
        })?;
    }
    if let Some((b, _)) = cli_or_xml(ov.culling, props, "culling", |p, n| p.bool(n))? {
        o.culling = b;
    }
    Ok(o)
}

/// Reads `bslc`'s `technique` option: "mis" (default, the renderer), "cull_only" (the culling
/// technique alone, weight 1) or "regular_cull_class" (regular cache connections restricted to the
/// pairs culling could select, weight 1); the last two estimate the same image (verification,
/// algorithm.md §d.9; see [`Techniques`]).
fn bslc_techniques(
    props: Option<&Props>,
    ov: &IntegratorOverrides,
) -> Result<Techniques, Diagnostic> {
    let t = cli_or_xml(ov.cull.technique.as_deref(), props, "technique", |p, n| {
        p.string(n)
    })?;
    match t {
        None | Some(("mis", _)) => Ok(Techniques::All),
        Some(("cull_only", _)) => Ok(Techniques::ExtraOnly),
        Some(("regular_cull_class", _)) => Ok(Techniques::RegularInExtraClass),
        Some((other, span)) => Err(Diagnostic::error(
            format!("bslc: technique must be mis, cull_only or regular_cull_class, not '{other}'"),
            span,
        )),
    }
}

/// Reads the settings shared by `bdpt` and `lvcbpt` (see `integrator::bdpt` docs).
fn bdpt_settings(
    props: Option<&Props>,
    overrides: &IntegratorOverrides,
) -> Result<BdptSettings, Diagnostic> {
    use super::bdpt::mis::Heuristic;
    let mut set = BdptSettings::default();
    if let Some(p) = props {
        let span = |n: &str| p.property(n).map(|x| x.value_span);
        set.max_depth = p.int_or("max_depth", -1)?.clamp(-2, i32::MAX as i64) as i32;
        set.rr_depth = p
            .int_or("rr_depth", 5)?
            .clamp(i32::MIN as i64, i32::MAX as i64) as i32;
        set.hide_emitters = p.bool_or("hide_emitters", false)?;
        set.heuristic = match p.string("heuristic")? {
            None | Some("balance") => Heuristic::Balance,
            Some("power") => Heuristic::Power,
            Some(other) => {
                return Err(Diagnostic::error(
                    format!("heuristic must be 'balance' or 'power', not '{other}'"),
                    span("heuristic"),
                ))
            }
        };
        if p.bool_or("power_heuristic", false)? {
            set.heuristic = Heuristic::Power;
        }
        if let Some(st) = p.string("strategy")? {
            let parsed: Option<(u32, u32)> = st
                .split_once(',')
                .and_then(|(a, b)| Some((a.trim().parse().ok()?, b.trim().parse().ok()?)));
            match parsed {
                Some((s, t)) if t >= 1 => set.strategy = Some((s, t)),
                _ => {
                    return Err(Diagnostic::error(
                        format!("strategy must be 's,t' with t >= 1, not '{st}'"),
                        span("strategy"),
                    ))
                }
            }
        }
        set.unweighted = p.bool_or("unweighted", false)?;
        let d = p.int_or("strategy_max_depth", 4)?;
        if !(1..=16).contains(&d) {
            return Err(Diagnostic::error(
                "strategy_max_depth must be in 1..=16",
                span("strategy_max_depth"),
            ));
        }
        if p.bool_or("strategy_images", false)? {
            set.strategy_max_depth = d as u32;
        }
        if set.rr_depth <= 0 {
            return Err(Diagnostic::error(
                "rr_depth must be positive",
                span("rr_depth"),
            ));
        }
    }
    if let Some(d) = overrides.max_depth {
        set.max_depth = d.clamp(-2, i32::MAX as i64) as i32;
    }
    if set.max_depth < -1 {
        return Err(Diagnostic::error(
            "max_depth must be -1 (unbounded) or >= 0",
            props.and_then(|p| p.property("max_depth").map(|x| x.value_span)),
        ));
    }
    Ok(set)
}
