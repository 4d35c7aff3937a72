//! OpenEXR through the `exr` crate.
//!
//! Writing: one part (Mitsuba's `mi.Bitmap` reads only the first), scan lines, 32-bit float
//! samples, metadata as string attributes of that part's header. Compression is lossless,
//! [`ExrCompression::Zip`] (16-line blocks) by default: the smallest files, but the slowest to
//! write. Measured for 1920x1080 with 12 channels of incompressible floats (release build,
//! shared 2-core machine): none 0.13 s / 100 MB, PIZ 2.0 s / 63 MB, ZIP16 3.8 s / 33 MB; for
//! smooth data ZIP16 took 0.9 s and gave 0.9 MB. Use [`write_exr_with`] and `None` for
//! frequent intermediate writes.
//!
//! Reading: the first layer that has `R`, `G`, `B` (else the first layer), all of its channels,
//! half / float / uint samples converted to `f32`, the largest resolution level of mip/rip maps.
//! Pixels are those of the data window; its offset is ignored. Channels are returned with `R, G,
//! B, A` (or `Y`) first, the rest in file order (alphabetical).

use crate::atomic::write_atomic;
use crate::error::{ImageError, ImageErrorKind};
use crate::{Channel, Image};
use exr::prelude::{
    AnyChannel, AnyChannels, AttributeValue, Encoding, FlatSamples, Layer, LayerAttributes, Text,
    WritableImage,
};
use std::path::Path;

/// Header attribute names that OpenEXR or the `exr` crate own; metadata may not use them.
const RESERVED: &[&str] = &[
    "tiles",
    "name",
    "type",
    "version",
    "chunkCount",
    "maxSamplesPerPixel",
    "channels",
    "compression",
    "dataWindow",
    "displayWindow",
    "lineOrder",
    "pixelAspectRatio",
    "screenWindowCenter",
    "screenWindowWidth",
    "whiteLuminance",
    "adoptedNeutral",
    "renderingTransform",
    "lookModTransform",
    "xDensity",
    "owner",
    "comments",
    "capDate",
    "utcOffset",
    "longitude",
    "latitude",
    "altitude",
    "focus",
    "expTime",
    "aperture",
    "isoSpeed",
    "envmap",
    "keyCode",
    "timeCode",
    "wrapmodes",
    "framesPerSecond",
    "multiView",
    "worldToCamera",
    "worldToNDC",
    "deepImageState",
    "originalDataWindow",
    "dwaCompressionLevel",
    "preview",
    "view",
    "chromaticities",
    "near",
    "far",
    "fieldOfViewHorizontal",
    "fieldOfViewVertical",
    "software",
];

fn map_exr_error(path: &Path, e: exr::error::Error) -> ImageError {
    use exr::error::Error as E;
    match e {
        E::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            ImageError::format(path, "truncated EXR file")
        }
        E::Io(io) => ImageError::io(path, "EXR i/o error", &io),
        E::NotSupported(m) => ImageError::unsupported(path, format!("unsupported EXR: {m}")),
        E::Invalid(m) => ImageError::format(path, format!("invalid EXR: {m}")),
        E::Aborted => ImageError::format(path, "EXR reading aborted"),
    }
}

fn text(path: &Path, what: &str, s: &str) -> Result<Text, ImageError> {
    Text::new_or_none(s).ok_or_else(|| {
        ImageError::invalid(
            path,
            format!("{what} '{s}' has characters EXR text cannot hold"),
        )
    })
}

/// Lossless EXR compressions offered by the writer (see the module doc for their costs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ExrCompression {
    /// Raw samples: fastest, largest.
    None,
    /// PIZ (wavelet + Huffman): in between; good on noisy images.
    Piz,
    /// ZIP with 16-line blocks: smallest, slowest; the default.
    #[default]
    Zip,
}

/// Writes `image` as a single-part float32 ZIP-compressed EXR with `metadata` as string
/// attributes (e.g. integrator, spp, render time, seed, scene, version).
pub fn write_exr(
    path: impl AsRef<Path>,
    image: &Image,
    metadata: &[(String, String)],
) -> Result<(), ImageError> {
    write_exr_with(path, image, metadata, ExrCompression::Zip)
}

/// [`write_exr`] with a chosen compression.
pub fn write_exr_with(
    path: impl AsRef<Path>,
    image: &Image,
    metadata: &[(String, String)],
    compression: ExrCompression,
) -> Result<(), ImageError> {
    let path = path.as_ref();
    image.validate().map_err(|m| ImageError::invalid(path, m))?;
    if image.width > i32::MAX as usize / 2 || image.height > i32::MAX as usize / 2 {
        return Err(ImageError::invalid(path, "image too large for EXR"));
    }
    let mut attributes = LayerAttributes::default();
    for (k, v) in metadata {
        if k.is_empty() || RESERVED.contains(&k.as_str()) {
            return Err(ImageError::invalid(
                path,
                format!("metadata key '{k}' is empty or a reserved EXR attribute name"),
            ));
        }
        let key = text(path, "metadata key", k)?;
        if attributes.other.contains_key(&key) {
            return Err(ImageError::invalid(
                path,
                format!("duplicate metadata key '{k}'"),
            ));
        }
        attributes
            .other
            .insert(key, AttributeValue::Text(text(path, "metadata value", v)?));
    }
    let mut list = exr::prelude::SmallVec::<[AnyChannel<FlatSamples>; 4]>::new();
    for c in &image.channels {
        let name = text(path, "channel name", &c.name)?;
        list.push(AnyChannel::new(name, FlatSamples::F32(c.data.clone())));
    }
    let layer = Layer::new(
        (image.width, image.height),
        attributes,
        Encoding {
            compression: match compression {
                ExrCompression::None => exr::prelude::Compression::Uncompressed,
                ExrCompression::Piz => exr::prelude::Compression::PIZ,
                ExrCompression::Zip => exr::prelude::Compression::ZIP16,
            },
            blocks: exr::prelude::Blocks::ScanLines,
            line_order: exr::prelude::LineOrder::Increasing,
        },
        AnyChannels::sort(list),
    );
    let exr_image = exr::prelude::Image::from_layer(layer);
    write_atomic(path, |w| {
        exr_image
            .write()
            .to_buffered(w)
            .map_err(|e| map_exr_error(path, e))
    })
}

/// Rejects headers whose pixel data could not possibly be in a file of `file_len` bytes, before
/// the `exr` crate allocates for them: a corrupt data window otherwise makes it request hundreds
/// of gigabytes, which aborts the process (found by the fuzz test). The bound allows 2048:1
/// compression (ZIP's ceiling is about 1032:1, RLE's 64:1) plus 256 MiB, and 8 GiB overall.
fn check_plausible_size(path: &Path, file_len: u64) -> Result<(), ImageError> {
    let meta =
        exr::meta::MetaData::read_from_file(path, false).map_err(|e| map_exr_error(path, e))?;
    let limit = (file_len.saturating_mul(2048).saturating_add(256 << 20)).min(8 << 30);
    let mut total: u64 = 0;
    for h in &meta.headers {
        if h.deep {
            return Err(ImageError::unsupported(
                path,
                "deep EXR data is not supported",
            ));
        }
        let samples = (h.layer_size.x() as u64)
            .saturating_mul(h.layer_size.y() as u64)
            .saturating_mul(h.channels.list.len() as u64);
        total = total.saturating_add(samples.saturating_mul(4));
        if (h.chunk_count as u64).saturating_mul(8) > file_len {
            return Err(ImageError::format(
                path,
                format!(
                    "invalid EXR: {} chunks cannot fit in {file_len} bytes",
                    h.chunk_count
                ),
            ));
        }
    }
    if total > limit {
        return Err(ImageError::format(
            path,
            format!(
                "invalid EXR: header declares {total} bytes of pixels in a {file_len}-byte file"
            ),
        ));
    }
    Ok(())
}

/// Reads an EXR (see the module doc for which layer and channels).
pub fn read_exr(path: impl AsRef<Path>) -> Result<Image, ImageError> {
    read_exr_with_metadata(path).map(|(img, _)| img)
}

/// Reads an EXR and the string attributes of the chosen part's header (the part's own custom
/// attributes, then the file-level ones), sorted by key.
pub fn read_exr_with_metadata(
    path: impl AsRef<Path>,
) -> Result<(Image, Vec<(String, String)>), ImageError> {
    use exr::prelude::ReadChannels;
    use exr::prelude::ReadLayers;
    let path = path.as_ref();
    let meta = std::fs::metadata(path).map_err(|e| ImageError::io(path, "cannot open", &e))?;
    if meta.is_dir() {
        return Err(ImageError::new(path, ImageErrorKind::Io, "is a directory"));
    }
    check_plausible_size(path, meta.len())?;
    let img = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .non_parallel()
        .from_file(path)
        .map_err(|e| map_exr_error(path, e))?;
    let has = |l: &Layer<AnyChannels<FlatSamples>>, n: &str| {
        l.channel_data.list.iter().any(|c| c.name.to_string() == n)
    };
    let layer = img
        .layer_data
        .iter()
        .find(|l| has(l, "R") && has(l, "G") && has(l, "B"))
        .or_else(|| img.layer_data.first())
        .ok_or_else(|| ImageError::format(path, "EXR file has no layers"))?;
    let (width, height) = (layer.size.x(), layer.size.y());
    let n = width
        .checked_mul(height)
        .ok_or_else(|| ImageError::format(path, "EXR size overflows"))?;
    let mut channels = Vec::with_capacity(layer.channel_data.list.len());
    for c in &layer.channel_data.list {
        let data: Vec<f32> = match &c.sample_data {
            FlatSamples::F16(v) => v.iter().map(|h| h.to_f32()).collect(),
            FlatSamples::F32(v) => v.clone(),
            FlatSamples::U32(v) => v.iter().map(|&u| u as f32).collect(),
        };
        if data.len() != n {
            return Err(ImageError::format(
                path,
                format!(
                    "channel '{}' has {} samples, expected {n}",
                    c.name,
                    data.len()
                ),
            ));
        }
        channels.push(Channel {
            name: c.name.to_string(),
            data,
        });
    }
    // Colour first: callers (and humans looking at a dump) expect R, G, B, A before AOVs.
    let rank = |name: &str| match name {
        "R" => 0,
        "G" => 1,
        "B" => 2,
        "A" => 3,
        "Y" => 4,
        _ => 5,
    };
    channels.sort_by_key(|c| rank(&c.name));
    let mut metadata = Vec::new();
    for other in [&layer.attributes.other, &img.attributes.other] {
        for (k, v) in other {
            if let AttributeValue::Text(t) = v {
                let key = k.to_string();
                if !metadata.iter().any(|(mk, _): &(String, String)| *mk == key) {
                    metadata.push((key, t.to_string()));
                }
            }
        }
    }
    metadata.sort();
    Ok((
        Image {
            width,
            height,
            channels,
        },
        metadata,
    ))
}
