//! Creates integrators by name from the scene's `<integrator>` node and command-line overrides,
//! and renders with whichever was chosen (enum dispatch over the concrete integrator types).
//!
//! Each integrator reads its own properties next to its code (`ao::from_props`,
//! `path::from_props`, `bdpt::classic::from_props`, `bdpt::lvc::from_props`,
//! `bdpt::bslc::from_props`); [`INTEGRATORS`] maps the XML names to them, and is the list that
//! "unsupported: integrator" errors print. This file keeps the registry, the properties every
//! Mitsuba integrator shares, Mitsuba's `moment` wrapper and the dispatch.

use super::ao::AoIntegrator;
use super::bdpt::{BdptIntegrator, BslcIntegrator, LvcBptIntegrator, NoExtra};
use super::path::PathIntegrator;
use super::{render_with, Budget, Progress, RenderControl, RenderOutput};
use crate::plugin::Registry;
use crate::scene::Scene;
use bslc_scene::{Diagnostic, ObjectId, Props, SceneDesc};

/// The integrators that can be instantiated.
pub enum AnyIntegrator {
    Ao(AoIntegrator),
    Path(PathIntegrator),
    Bdpt(BdptIntegrator),
    Lvc(Box<LvcBptIntegrator<NoExtra>>),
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
    /// Merging options of `vcm` / `bslcvcm` (command line), applied over the XML properties.
    pub merge: MergeOverrides,
}

/// Command-line values of the merging options of `vcm` and `bslcvcm` (`None`: keep the XML value
/// or the default), checked like the XML properties of the same name.
#[derive(Clone, Debug, Default)]
pub struct MergeOverrides {
    pub radius: Option<f64>,
    pub radius_pixels: Option<f64>,
    pub radius_factor: Option<f64>,
    pub radius_alpha: Option<f64>,
    pub mode: Option<String>,
}

impl MergeOverrides {
    /// Whether any option is set.
    pub fn any(&self) -> bool {
        self.radius.is_some()
            || self.radius_pixels.is_some()
            || self.radius_factor.is_some()
            || self.radius_alpha.is_some()
            || self.mode.is_some()
    }
}

/// Command-line values of `bslc`'s options (`None`: keep the XML value or the default). Strings
/// are parsed and checked like the XML properties of the same name.
#[derive(Clone, Debug, Default)]
pub struct CullOverrides {
    /// Absolute C (`--cull-c`, XML `c`).
    pub c: Option<f64>,
    /// C relative to the squared bounding-sphere radius (`--cull-c-rel`, XML `c_rel`).
    pub c_rel: Option<f64>,
    pub alpha_max: Option<f64>,
    pub rng: Option<String>,
    pub culling: Option<bool>,
    pub technique: Option<String>,
    pub anisotropic: Option<bool>,
    /// Near-specular cut of light vertices (`--light-alpha-min`, XML `light_alpha_min`).
    pub light_alpha_min: Option<f64>,
}

impl CullOverrides {
    /// Whether any option is set.
    pub fn any(&self) -> bool {
        self.c.is_some()
            || self.c_rel.is_some()
            || self.alpha_max.is_some()
            || self.rng.is_some()
            || self.culling.is_some()
            || self.technique.is_some()
            || self.anisotropic.is_some()
            || self.light_alpha_min.is_some()
    }
}

/// What an integrator's `from_props` reads: the type being built (several names share one
/// reader), the scene's `<integrator>` properties (`None` without one) and the command line.
pub struct IntegratorArgs<'a, 'p> {
    pub name: &'a str,
    pub props: Option<&'a Props<'p>>,
    pub overrides: &'a IntegratorOverrides,
    /// Warnings of the reader (in addition to the unused properties).
    pub warnings: &'a mut Vec<Diagnostic>,
}

/// Reads an integrator's properties.
pub type IntegratorCtor = fn(&mut IntegratorArgs) -> Result<AnyIntegrator, Diagnostic>;

/// The integrators, by XML `type=` name. `direct` and `ptracer` are rendered by the path tracer
/// (same expectation); `moment` is Mitsuba's wrapper, unwrapped before the lookup.
pub static INTEGRATORS: Registry<IntegratorCtor> = Registry::new(
    "integrator",
    &[
        ("ao", super::ao::from_props),
        ("normals", super::ao::from_props),
        ("path", super::path::from_props),
        ("direct", super::path::from_props),
        ("ptracer", super::path::from_props),
        ("moment", |_| {
            Err(Diagnostic::error(
                "moment wraps another integrator: name that one",
                None,
            ))
        }),
        ("bdpt", super::bdpt::classic::from_props),
        ("lvcbpt", super::bdpt::lvc::from_props),
        ("bslc", super::bdpt::bslc::from_props),
        ("vcm", super::bdpt::vcm::from_props),
        ("bslcvcm", super::bdpt::vcm::from_props_culling),
    ],
);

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
    if name != "bslc" && name != "bslcvcm" && overrides.cull.any() {
        return Err(Diagnostic::error(
            format!("culling options (c, c_rel, alpha_max, rng, culling, technique, anisotropic, light_alpha_min) apply to the bslc and bslcvcm integrators only, not '{name}'"),
            None,
        ));
    }
    if name != "vcm" && name != "bslcvcm" && overrides.merge.any() {
        return Err(Diagnostic::error(
            format!("merging options (radius, radius_pixels, radius_factor, radius_alpha, vcm mode) apply to the vcm and bslcvcm integrators only, not '{name}'"),
            None,
        ));
    }
    let mut warnings = Vec::new();
    let Some(ctor) = INTEGRATORS.find(&name) else {
        let span = node.map(|n| desc.object(n).type_span);
        let names: Vec<&str> = INTEGRATORS.names().collect();
        return Err(Diagnostic::error(
            format!(
                "unsupported: integrator '{name}' (supported: {})",
                names.join(", ")
            ),
            span.filter(|_| overrides.type_name.is_none()),
        ));
    };
    let integrator = ctor(&mut IntegratorArgs {
        name: &name,
        props: props.as_ref(),
        overrides,
        warnings: &mut warnings,
    })?;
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
            AnyIntegrator::Lvc(i) => {
                render_with(scene, i.as_mut(), budget, seed, control, progress)
            }
            AnyIntegrator::Bslc(i) => {
                render_with(scene, i.as_mut(), budget, seed, control, progress)
            }
        }
    }
}
