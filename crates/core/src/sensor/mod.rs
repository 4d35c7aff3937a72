//! The sensor and the plugins nested in it, one file each: the `perspective` camera
//! ([`perspective`]), the `hdrfilm` ([`hdrfilm`]), reconstruction filters ([`rfilter`]) and
//! samplers ([`sampler`]). Each reads its own properties; the registries below map the XML names
//! to them. The camera model is evaluated in `crate::camera`, filters in `crate::film`.

pub mod hdrfilm;
pub mod perspective;
pub mod rfilter;
pub mod sampler;

use crate::camera::Camera;
use crate::film::Filter;
use crate::plugin::{BResult, BuildCtx, Registry};
use bslc_scene::{ObjectId, Props};

/// What the sensor contributes to the scene: the camera, the pixel filter and the sample count.
pub(crate) struct SensorParts {
    pub camera: Camera,
    pub filter: Filter,
    pub spp: u32,
}

/// Reads a sensor (with its nested film and sampler).
pub(crate) type SensorCtor = fn(&mut BuildCtx, &Props) -> BResult<SensorParts>;
/// Reads a film: (width, height, filter).
pub(crate) type FilmCtor = fn(&mut BuildCtx, &Props) -> BResult<(u32, u32, Filter)>;
/// Reads a reconstruction filter.
pub(crate) type FilterCtor = fn(&mut BuildCtx, &Props) -> BResult<Filter>;
/// Reads a sampler: the sample count per pixel.
pub(crate) type SamplerCtor = fn(&mut BuildCtx, &Props) -> BResult<u32>;

pub(crate) static SENSORS: Registry<SensorCtor> =
    Registry::new("sensor", &[("perspective", perspective::from_props)]);

pub(crate) static FILMS: Registry<FilmCtor> =
    Registry::new("film", &[("hdrfilm", hdrfilm::from_props)]);

pub(crate) static RFILTERS: Registry<FilterCtor> = Registry::new(
    "rfilter",
    &[
        ("box", rfilter::box_filter),
        ("tent", rfilter::tent),
        ("gaussian", rfilter::gaussian),
    ],
);

/// Mitsuba's samplers: bslc renders every one with its independent sampler (a warning says so
/// for the others) and reads their common properties.
pub(crate) static SAMPLERS: Registry<SamplerCtor> = Registry::new(
    "sampler",
    &[
        ("independent", sampler::from_props),
        ("stratified", sampler::from_props),
        ("multijitter", sampler::from_props),
        ("ldsampler", sampler::from_props),
        ("orthogonal", sampler::from_props),
    ],
);

/// Reads plugin `id` of a registry: looks the constructor up, runs it on the object's
/// properties and reports the properties it did not read.
pub(crate) fn read<C: Copy, T>(
    ctx: &mut BuildCtx,
    registry: &Registry<C>,
    id: ObjectId,
    run: impl FnOnce(C, &mut BuildCtx, &Props) -> BResult<T>,
) -> BResult<T> {
    let ctor = registry.get(ctx.desc, id)?;
    let p = Props::new(ctx.desc, id);
    let v = run(ctor, ctx, &p)?;
    ctx.finish(&p);
    Ok(v)
}
