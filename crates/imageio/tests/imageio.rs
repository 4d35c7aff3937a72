//! Integration tests of bslc-imageio: round trips, the Mitsuba reference EXR, sRGB handling,
//! atomic writes and robustness against truncated / mutated files.

use bslc_imageio::*;
use bslc_testkit::rng::XorShift;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// A fresh empty directory for one test (no tempfile crate: the process id and the name keep
/// concurrent test binaries apart).
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bslc-imageio-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A deterministic test image with values spanning darks, mid-tones and > 1 highlights.
fn test_image(w: usize, h: usize) -> Image {
    let mut rgb = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let t = (x + y * w) as f32;
            rgb.extend_from_slice(&[t * 0.01, (x as f32) / w as f32, 1.5 - (y as f32) * 0.1]);
        }
    }
    Image::rgb(w, h, rgb)
}

#[test]
fn exr_round_trip_keeps_aovs_and_metadata() {
    let dir = scratch("exr-rt");
    let mut img = test_image(7, 5);
    let albedo: Vec<f32> = (0..7 * 5 * 3).map(|i| i as f32 / 105.0).collect();
    let normal: Vec<f32> = (0..7 * 5 * 3).map(|i| -(i as f32) * 0.25).collect();
    img.add_channels("albedo", &albedo);
    img.add_channels("nn", &normal);
    let meta = vec![
        ("integrator".to_string(), "bslc".to_string()),
        ("spp".to_string(), "64".to_string()),
        ("seed".to_string(), "7".to_string()),
    ];
    let p = dir.join("out.exr");
    write_image(&p, &img, &meta, 0.0).unwrap();
    let (back, back_meta) = read_exr_with_metadata(&p).unwrap();
    assert_eq!((back.width, back.height), (7, 5));
    // Colour first, then the AOVs; float32 storage is lossless.
    let names: Vec<&str> = back.channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(&names[..3], &["R", "G", "B"]);
    assert_eq!(back.channels.len(), 9);
    for c in &img.channels {
        assert_eq!(
            back.channel(&c.name).unwrap().data,
            c.data,
            "channel {}",
            c.name
        );
    }
    for (k, v) in &meta {
        assert!(
            back_meta.contains(&(k.clone(), v.clone())),
            "{k} missing in {back_meta:?}"
        );
    }
    assert_eq!(
        entries(&dir),
        vec!["out.exr".to_string()],
        "temporary file left behind"
    );
}

#[test]
fn exr_rejects_reserved_metadata_keys_and_bad_images() {
    let dir = scratch("exr-bad");
    let img = test_image(2, 2);
    let e = write_exr(dir.join("a.exr"), &img, &[("channels".into(), "x".into())]).unwrap_err();
    assert_eq!(e.kind, ImageErrorKind::InvalidImage);
    let mut bad = test_image(2, 2);
    bad.channels[1].data.pop();
    let e = write_exr(dir.join("b.exr"), &bad, &[]).unwrap_err();
    assert!(
        e.to_string()
            .contains("channel 'G' has 3 samples, expected 4"),
        "{e}"
    );
    assert!(entries(&dir).is_empty());
}

#[test]
fn reads_mitsuba_reference_exr() {
    // infinite_mirrors/refs/scene_ref_rgb.exr of mitsuba-data (32x32 float RGB). Expected numbers
    // from Mitsuba 3.9.1: np.array(mi.Bitmap(path)): mean per channel and pixel (0, 0).
    let img = read_image(data("infinite_mirrors_ref_rgb.exr")).unwrap();
    assert_eq!((img.width, img.height, img.channels.len()), (32, 32, 3));
    let mean = |c: &str| {
        let d = &img.channel(c).unwrap().data;
        d.iter().map(|&v| v as f64).sum::<f64>() / d.len() as f64
    };
    for (c, m) in [("R", 0.5415369), ("G", 0.4391231), ("B", 0.3852962)] {
        assert!((mean(c) - m).abs() < 1e-6, "{c}: {} vs {m}", mean(c));
    }
    let p = img.rgb_at(0, 0).unwrap();
    let expect = [0.28544262f32, 0.11726825, 0.0436342];
    for k in 0..3 {
        assert!((p[k] - expect[k]).abs() < 1e-7, "{p:?}");
    }
    // Pixel (x = 10, y = 16) = a[16, 10] in numpy's (row, column) order.
    let q = img.rgb_at(10, 16).unwrap();
    let expect = [0.33648205f32, 0.14898965, 0.08047153];
    for k in 0..3 {
        assert!((q[k] - expect[k]).abs() < 1e-7, "{q:?}");
    }
}

#[test]
fn exr_compressions_are_lossless() {
    let dir = scratch("exr-comp");
    let mut img = test_image(33, 17);
    img.add_channel("A", (0..33 * 17).map(|i| (i % 5) as f32 * 0.25).collect());
    for c in [
        ExrCompression::None,
        ExrCompression::Piz,
        ExrCompression::Zip,
    ] {
        let p = dir.join(format!("{c:?}.exr"));
        write_exr_with(&p, &img, &[], c).unwrap();
        let back = read_exr(&p).unwrap();
        assert_eq!(
            back.to_rgba_interleaved(),
            img.to_rgba_interleaved(),
            "{c:?}"
        );
    }
}

#[test]
fn rgba_helpers() {
    let mut img = Image::rgb(2, 1, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    assert_eq!(img.rgb_at(1, 0), Some([4.0, 5.0, 6.0]));
    assert_eq!(img.rgb_at(2, 0), None);
    assert_eq!(img.alpha_at(0, 0), Some(1.0));
    assert_eq!(
        img.to_rgba_interleaved().unwrap(),
        vec![1.0, 2.0, 3.0, 1.0, 4.0, 5.0, 6.0, 1.0]
    );
    img.add_channel("A", vec![0.5, 0.25]);
    assert_eq!(img.alpha_at(1, 0), Some(0.25));
    assert_eq!(img.to_rgba_interleaved().unwrap()[7], 0.25);
    img.add_channels("albedo", &[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
    assert_eq!(img.channel("albedo.G").unwrap().data, vec![0.2, 0.5]);
    assert_eq!(img.validate(), Ok(()));
    img.add_channel("A", vec![0.0, 0.0]);
    assert_eq!(
        img.validate(),
        Err("duplicate channel name 'A'".to_string())
    );
}

#[test]
fn reads_half_float_grey_exr() {
    use exr::prelude::*;
    let dir = scratch("exr-half");
    let p = dir.join("y.exr");
    let vals: Vec<f16> = [0.5f32, 2.0, -1.0, 1024.0, 0.25, 3.0]
        .iter()
        .map(|&v| f16::from_f32(v))
        .collect();
    let ch = AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new(
        "Y",
        FlatSamples::F16(vals),
    )]));
    let layer = Layer::new(
        (3, 2),
        LayerAttributes::default(),
        Encoding::UNCOMPRESSED,
        ch,
    );
    Image::from_layer(layer).write().to_file(&p).unwrap();
    let img = read_image(&p).unwrap();
    assert_eq!((img.width, img.height), (3, 2));
    assert_eq!(img.channels[0].name, "Y");
    assert_eq!(
        img.channels[0].data,
        vec![0.5, 2.0, -1.0, 1024.0, 0.25, 3.0]
    );
    // Grey replicates into colour.
    assert_eq!(img.rgb_at(1, 1), Some([0.25, 0.25, 0.25]));
}

#[test]
fn pfm_round_trip_and_bottom_up_layout() {
    let dir = scratch("pfm");
    let img = test_image(4, 3);
    let p = dir.join("a.pfm");
    write_image(&p, &img, &[], 0.0).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let header = b"PF\n4 3\n-1.0\n";
    assert_eq!(&bytes[..header.len()], header);
    assert_eq!(bytes.len(), header.len() + 4 * 3 * 12);
    // The first stored pixel is the bottom-left one (x = 0, y = 2), little endian.
    let first = f32::from_le_bytes(bytes[header.len()..header.len() + 4].try_into().unwrap());
    assert_eq!(first, img.channel("R").unwrap().data[2 * 4]);
    let back = read_image(&p).unwrap();
    assert_eq!(back.width, 4);
    for c in ["R", "G", "B"] {
        assert_eq!(back.channel(c).unwrap().data, img.channel(c).unwrap().data);
    }
}

#[test]
fn png_values_follow_exposure_and_srgb() {
    let dir = scratch("png");
    // Linear inputs chosen to hit the toe, the power segment and clamping.
    let vals = [0.0f32, 0.001, 0.05, 0.18, 0.5, 0.8, 3.0, -1.0, f32::NAN];
    let mut rgb = Vec::new();
    for &v in &vals {
        rgb.extend_from_slice(&[v, v * 0.5, 0.25]);
    }
    let img = Image::rgb(vals.len(), 1, rgb);
    let p = dir.join("a.png");
    write_png(&p, &img, 1.0).unwrap();
    let raw = read_image_with(&p, Decode::Raw).unwrap();
    let lin = read_image(&p).unwrap();
    for (i, &v) in vals.iter().enumerate() {
        let x = if v.is_nan() {
            0.0
        } else {
            (2.0 * v).clamp(0.0, 1.0)
        };
        let code = (linear_to_srgb(x) * 255.0 + 0.5).floor();
        let r = raw.channel("R").unwrap().data[i] * 255.0;
        assert!((r - code).abs() < 1e-3, "value {v}: code {r} vs {code}");
        // Decoding gives back the exposed linear value up to 8-bit quantisation: half a code step
        // times the slope of the EOTF, which is at most 2.4 / 1.055 (at code 255).
        let l = lin.channel("R").unwrap().data[i];
        assert!(
            (l - x).abs() <= 0.5 * (2.4 / 1.055) / 255.0 + 1e-6,
            "value {v}: {l} vs {x}"
        );
    }
    // The spot values of the sRGB curve: 0.18 exposed by one stop = 0.36 → 161.73 → code 162 (computed with Python).
    assert_eq!((raw.channel("R").unwrap().data[3] * 255.0).round(), 162.0);
    assert_eq!(raw.channel("R").unwrap().data[6], 1.0);
    assert_eq!(raw.channel("R").unwrap().data[7], 0.0);
}

#[test]
fn png_mask_decodes_linear_and_raw_like_mitsuba() {
    // leaf_mask.png of mitsuba-data: 8-bit grey + alpha, 239 x 241. Expected means from Mitsuba
    // 3.9.1: raw Y = np.array(mi.Bitmap(p)) / 255, linear via Bitmap.convert(YA, Float32,
    // srgb_gamma=False); alpha is never decoded.
    let raw = read_image_with(data("leaf_mask.png"), Decode::Raw).unwrap();
    let lin = read_image_with(data("leaf_mask.png"), Decode::Linear).unwrap();
    assert_eq!((raw.width, raw.height), (239, 241));
    let names: Vec<&str> = raw.channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["Y", "A"]);
    let mean = |img: &Image, c: &str| {
        let d = &img.channel(c).unwrap().data;
        d.iter().map(|&v| v as f64).sum::<f64>() / d.len() as f64
    };
    assert!((mean(&raw, "Y") - 0.4453619667).abs() < 1e-6);
    assert!((mean(&lin, "Y") - 0.4439353685).abs() < 1e-6);
    assert!((mean(&raw, "A") - 0.9999668431).abs() < 1e-6);
    assert!((mean(&lin, "A") - 0.9999668431).abs() < 1e-6);
    // Pixel (x = 101, y = 0) is 82/255 = 0.3216 raw and 0.08437628 linear (Mitsuba).
    assert!((raw.channel("Y").unwrap().data[101] - 0.32156863).abs() < 1e-6);
    assert!((lin.channel("Y").unwrap().data[101] - 0.08437628).abs() < 1e-6);
}

#[test]
fn unknown_extension_lists_supported_ones() {
    let dir = scratch("ext");
    let e = write_image(dir.join("a.tiff"), &test_image(2, 2), &[], 0.0).unwrap_err();
    assert_eq!(e.kind, ImageErrorKind::Unsupported);
    assert!(e.to_string().contains(".exr, .png, .pfm"), "{e}");
    assert!(e.to_string().contains("a.tiff"), "{e}");
    let e = read_image(dir.join("a.tga")).unwrap_err();
    assert!(e.to_string().contains(".exr, .pfm, .png"), "{e}");
}

#[test]
fn writing_into_missing_directory_fails_cleanly() {
    let dir = scratch("missing");
    let p = dir.join("no/such/dir/out.exr");
    for ext in ["exr", "png", "pfm"] {
        let e = write_image(p.with_extension(ext), &test_image(2, 2), &[], 0.0).unwrap_err();
        assert_eq!(e.kind, ImageErrorKind::Io, "{e}");
        assert!(e.to_string().contains("no/such/dir/out"), "{e}");
    }
    assert!(entries(&dir).is_empty());
}

#[test]
fn failed_write_keeps_previous_image_intact() {
    let dir = scratch("atomic");
    for ext in ["exr", "png", "pfm"] {
        let p = dir.join(format!("img.{ext}"));
        write_image(&p, &test_image(3, 3), &[], 0.0).unwrap();
        let before = std::fs::read(&p).unwrap();
        let mut bad = test_image(3, 3);
        bad.channels[2].data.truncate(4);
        let e = write_image(&p, &bad, &[], 0.0).unwrap_err();
        assert_eq!(e.kind, ImageErrorKind::InvalidImage);
        assert_eq!(std::fs::read(&p).unwrap(), before, "{ext}: target changed");
    }
    // A failure after the temporary was fully written: the rename onto a directory fails. The
    // temporary must be removed and the directory left as it was.
    let target = dir.join("taken.exr");
    std::fs::create_dir(&target).unwrap();
    std::fs::write(target.join("keep"), b"x").unwrap();
    let e = write_exr(&target, &test_image(3, 3), &[]).unwrap_err();
    assert_eq!(e.kind, ImageErrorKind::Io, "{e}");
    assert_eq!(
        entries(&dir),
        vec!["img.exr", "img.pfm", "img.png", "taken.exr"]
    );
    assert_eq!(entries(&target), vec!["keep"]);
}

#[test]
fn missing_and_garbage_files_are_errors_naming_the_file() {
    let dir = scratch("garbage");
    let e = read_image(dir.join("none.exr")).unwrap_err();
    assert_eq!(e.kind, ImageErrorKind::Io);
    assert!(e.to_string().contains("none.exr"));
    for ext in ["exr", "png", "pfm", "jpg", "bmp", "hdr"] {
        let p = dir.join(format!("junk.{ext}"));
        std::fs::write(&p, b"this is not an image at all, just some text\n").unwrap();
        let e = read_image(&p).unwrap_err();
        assert!(e.to_string().contains(&format!("junk.{ext}")), "{e}");
        assert_ne!(e.kind, ImageErrorKind::InvalidImage, "{e}");
    }
}

/// Truncated and byte-mutated copies of valid files of every readable format must give errors
/// (or, for harmless mutations, images), never panics.
#[test]
fn fuzzed_files_never_panic() {
    let dir = scratch("fuzz");
    let mut seeds: Vec<(String, Vec<u8>)> = Vec::new();
    seeds.push((
        "exr".into(),
        std::fs::read(data("infinite_mirrors_ref_rgb.exr")).unwrap(),
    ));
    seeds.push(("png".into(), std::fs::read(data("leaf_mask.png")).unwrap()));
    let small = test_image(6, 5);
    let mut aov = small.clone();
    aov.add_channels("albedo", &[0.5; 90]);
    write_exr(dir.join("s.exr"), &aov, &[("spp".into(), "4".into())]).unwrap();
    write_pfm(dir.join("s.pfm"), &small).unwrap();
    write_png(dir.join("s.png"), &small, 0.0).unwrap();
    for ext in ["exr", "pfm", "png"] {
        seeds.push((
            ext.into(),
            std::fs::read(dir.join(format!("s.{ext}"))).unwrap(),
        ));
    }
    // JPEG, BMP and HDR seeds made by the image crate itself.
    let rgb8 = image::RgbImage::from_fn(9, 7, |x, y| {
        image::Rgb([(x * 25) as u8, (y * 30) as u8, 77])
    });
    for (ext, fmt) in [
        ("jpg", image::ImageFormat::Jpeg),
        ("bmp", image::ImageFormat::Bmp),
    ] {
        let mut buf = std::io::Cursor::new(Vec::new());
        rgb8.write_to(&mut buf, fmt).unwrap();
        seeds.push((ext.into(), buf.into_inner()));
    }
    let rgbf = image::Rgb32FImage::from_fn(9, 7, |x, y| image::Rgb([x as f32, y as f32, 0.5]));
    let mut buf = std::io::Cursor::new(Vec::new());
    image::DynamicImage::ImageRgb32F(rgbf)
        .write_to(&mut buf, image::ImageFormat::Hdr)
        .unwrap();
    seeds.push(("hdr".into(), buf.into_inner()));

    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    let mut errors = 0usize;
    let mut cases = 0usize;
    for (ext, seed) in &seeds {
        let p = dir.join(format!("case.{ext}"));
        for case in 0..150 {
            let mut bytes = seed.clone();
            if case % 3 == 0 {
                let cut = (rng.next_u64() as usize) % bytes.len();
                bytes.truncate(cut);
            } else {
                let flips = 1 + (rng.next_u64() % 8) as usize;
                for _ in 0..flips {
                    let i = (rng.next_u64() as usize) % bytes.len();
                    bytes[i] = rng.next_u64() as u8;
                }
            }
            std::fs::write(&p, &bytes).unwrap();
            cases += 1;
            if read_image(&p).is_err() {
                errors += 1;
            }
        }
    }
    // Truncation alone (a third of the cases) must always be detected.
    assert!(errors >= cases / 3, "{errors} errors in {cases} cases");
}

/// The extra tier: many more mutations of the EXR seeds (the `exr` crate has the most complex
/// parser of the ones we use). Also writes `bslc-imageio-aov.exr` for a manual Mitsuba check.
#[test]
#[ignore = "long: many more EXR mutations (~10 s)"]
fn fuzzed_exr_heavy() {
    let dir = scratch("fuzz-heavy");
    let mut img = test_image(40, 30);
    img.add_channels("albedo", &vec![0.25; 40 * 30 * 3]);
    let meta = [
        ("spp".to_string(), "16".to_string()),
        ("integrator".into(), "bdpt".into()),
    ];
    write_exr(dir.join("s.exr"), &img, &meta).unwrap();
    let _ = std::fs::copy(
        dir.join("s.exr"),
        std::env::temp_dir().join("bslc-imageio-aov.exr"),
    );
    let seeds = [
        std::fs::read(data("infinite_mirrors_ref_rgb.exr")).unwrap(),
        std::fs::read(dir.join("s.exr")).unwrap(),
    ];
    let mut rng = XorShift(12345);
    let p = dir.join("case.exr");
    let mut ok = 0;
    for case in 0..6000 {
        let mut bytes = seeds[case % 2].clone();
        // Mutations concentrated on the header (first 400 bytes) half of the time.
        let span = if case % 4 < 2 {
            400.min(bytes.len())
        } else {
            bytes.len()
        };
        if case % 5 == 0 {
            bytes.truncate((rng.next_u64() as usize) % bytes.len());
        } else {
            for _ in 0..1 + rng.next_u64() % 4 {
                let i = (rng.next_u64() as usize) % span;
                bytes[i] = rng.next_u64() as u8;
            }
        }
        std::fs::write(&p, &bytes).unwrap();
        if read_image(&p).is_ok() {
            ok += 1;
        }
    }
    assert!(ok < 6000);
}
