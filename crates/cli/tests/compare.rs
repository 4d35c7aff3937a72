//! `bslc compare`: metric values on images with known errors, JSON and error-image output, and
//! clean failures (exit code 2, no panic) on bad input.

mod common;

use bslc_imageio::{Decode, Image};
use common::{run, scratch};
use std::path::Path;

/// Writes an RGB EXR whose pixel i has colour f(i).
fn write(path: &Path, w: usize, h: usize, f: impl Fn(usize) -> [f32; 3], meta: &[(&str, &str)]) {
    let data: Vec<f32> = (0..w * h).flat_map(&f).collect();
    let meta: Vec<(String, String)> = meta
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    bslc_imageio::write_image(path, &Image::rgb(w, h, data), &meta, 0.0).unwrap();
}

/// The numbers of JSON key `key` (first occurrence after `after`), e.g. `"rel_mse": 1e-2`.
fn number(json: &str, after: &str, key: &str) -> f64 {
    let start = json
        .find(after)
        .unwrap_or_else(|| panic!("no {after} in {json}"));
    let rest = &json[start..];
    let k = format!("\"{key}\": ");
    let i = rest
        .find(&k)
        .unwrap_or_else(|| panic!("no {key} in {rest}"))
        + k.len();
    let end = rest[i..].find([',', '}', ']']).unwrap();
    rest[i..i + end]
        .trim()
        .trim_start_matches('[')
        .parse()
        .unwrap()
}

#[test]
fn json_metrics_match_hand_computed_values() {
    let dir = scratch("json");
    // Reference 1.0 everywhere; image A = 1.1 everywhere; image B: one firefly in 2000 pixels.
    write(&dir.join("ref.exr"), 40, 50, |_| [1.0, 1.0, 1.0], &[]);
    write(
        &dir.join("a.exr"),
        40,
        50,
        |_| [1.1, 1.1, 1.1],
        &[("render_time", "1.500")],
    );
    write(
        &dir.join("b.exr"),
        40,
        50,
        |i| if i == 17 { [11.0; 3] } else { [1.0; 3] },
        &[],
    );
    let r = run(&dir, &["compare", "ref.exr", "a.exr", "b.exr", "--json"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let j = &r.stdout;
    let rel_a = number(j, "a.exr", "rel_mse");
    assert!((rel_a - 0.01 / 1.01).abs() < 1e-6, "{rel_a}");
    let mse_a = number(j, "a.exr", "mse");
    assert!((mse_a - 0.01).abs() < 1e-6, "{mse_a}");
    let ratio = number(j, "\"a.exr\"", "mean_ratio");
    assert!((ratio - 1.1).abs() < 1e-6, "{ratio}");
    // Firefly: relMSE = 100/1.01 / 2000; trimming 0.1 % (2 pixels) removes it entirely.
    let rel_b = number(j, "b.exr", "rel_mse");
    assert!((rel_b - 100.0 / 1.01 / 2000.0).abs() < 1e-6, "{rel_b}");
    let rob_b = number(j, "b.exr", "rel_mse_robust");
    assert!(rob_b.abs() < 1e-12, "{rob_b}");
    // EXR metadata is passed through (the harness reads render_time from it).
    assert!(j.contains("\"render_time\": \"1.500\""), "{j}");
}

#[test]
fn region_metrics_cover_only_the_region() {
    let dir = scratch("region");
    write(&dir.join("ref.exr"), 8, 8, |_| [1.0; 3], &[]);
    // Error 0.5 only inside x in 2..4, y in 2..4.
    write(
        &dir.join("x.exr"),
        8,
        8,
        |i| {
            let (x, y) = (i % 8, i / 8);
            if (2..4).contains(&x) && (2..4).contains(&y) {
                [1.5; 3]
            } else {
                [1.0; 3]
            }
        },
        &[],
    );
    let r = run(
        &dir,
        &[
            "compare", "ref.exr", "x.exr", "--json", "--region", "2,2,2,2",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let whole = number(&r.stdout, "x.exr", "rel_mse");
    let region = number(&r.stdout, "\"region\": {", "rel_mse");
    assert!((whole - 0.25 / 1.01 * 4.0 / 64.0).abs() < 1e-7, "{whole}");
    assert!((region - 0.25 / 1.01).abs() < 1e-7, "{region}");
    let bad = run(
        &dir,
        &["compare", "ref.exr", "x.exr", "--region", "6,6,4,4"],
    );
    assert_eq!(bad.code, 2);
    assert!(bad.stderr.contains("outside"), "{}", bad.stderr);
}

#[test]
fn error_images_use_the_fixed_log_scale() {
    let dir = scratch("errimg");
    write(&dir.join("ref.exr"), 3, 1, |_| [1.0; 3], &[]);
    // Pixel 0 exact (black end), pixel 1 RMS relative error 10 (top end), pixel 2 error 0.1
    // (log10 = -1: t = 0.5 on the [-3, 1] scale, the middle stop 0.72, 0.18, 0.40).
    let e = |rel: f32| 1.0 + rel * (1.01f32).sqrt();
    write(
        &dir.join("img.exr"),
        3,
        1,
        |i| [[1.0; 3], [e(10.0); 3], [e(0.1); 3]][i],
        &[],
    );
    let r = run(
        &dir,
        &[
            "compare",
            "ref.exr",
            "img.exr",
            "--error-images",
            "err",
            "--previews",
            "prev",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("img.exr"), "{}", r.stdout);
    let png = bslc_imageio::read_image_with(dir.join("err/img-error.png"), Decode::Raw).unwrap();
    let want = [[0.0, 0.0, 0.02], [0.99, 0.99, 0.75], [0.72, 0.18, 0.40]];
    for (x, w) in want.iter().enumerate() {
        let got = png.rgb_at(x, 0).unwrap();
        for c in 0..3 {
            // 8-bit quantisation: half a step.
            assert!(
                (got[c] - w[c]).abs() < 0.6 / 255.0 + 1e-4,
                "px {x}: {got:?} vs {w:?}"
            );
        }
    }
    let prev = bslc_imageio::read_image(dir.join("prev/reference.png")).unwrap();
    assert_eq!((prev.width, prev.height), (3, 1));
    assert!(dir.join("prev/img.png").is_file());
}

#[test]
fn size_mismatch_is_a_clean_error() {
    let dir = scratch("size");
    write(&dir.join("ref.exr"), 8, 8, |_| [1.0; 3], &[]);
    write(&dir.join("small.exr"), 8, 4, |_| [1.0; 3], &[]);
    let r = run(
        &dir,
        &["compare", "ref.exr", "small.exr", "--error-images", "e"],
    );
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("size mismatch"), "{}", r.stderr);
    assert!(
        r.stderr.contains("8x4") && r.stderr.contains("8x8"),
        "{}",
        r.stderr
    );
    assert!(!r.stderr.contains("panicked"));
    // Nothing is written when an input is bad.
    assert!(!dir.join("e").exists());
}

#[test]
fn unreadable_files_are_clean_errors() {
    let dir = scratch("unreadable");
    write(&dir.join("ref.exr"), 4, 4, |_| [1.0; 3], &[]);
    std::fs::write(dir.join("junk.exr"), b"not an exr at all").unwrap();
    for (args, needle) in [
        (vec!["compare", "ref.exr", "missing.exr"], "missing.exr"),
        (vec!["compare", "ref.exr", "junk.exr"], "junk.exr"),
        (vec!["compare", "missing.exr", "ref.exr"], "missing.exr"),
        (vec!["compare", "ref.exr", "ref.txt"], "ref.txt"),
    ] {
        let r = run(&dir, &args);
        assert_eq!(r.code, 2, "{args:?}: {}", r.stderr);
        assert!(r.stderr.contains(needle), "{args:?}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    }
    // Missing image argument: a usage error, also exit code 2.
    assert_eq!(run(&dir, &["compare", "ref.exr"]).code, 2);
}

#[test]
fn non_finite_samples_are_counted_not_propagated() {
    let dir = scratch("nan");
    write(&dir.join("ref.exr"), 4, 1, |_| [1.0; 3], &[]);
    write(
        &dir.join("x.exr"),
        4,
        1,
        |i| {
            if i == 0 {
                [f32::NAN, 1.0, 1.0]
            } else {
                [1.0; 3]
            }
        },
        &[],
    );
    let r = run(&dir, &["compare", "ref.exr", "x.exr", "--json"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stderr.contains("1 non-finite"), "{}", r.stderr);
    // The NaN counts as 0: error (0 - 1)^2 / 1.01 in one of 12 samples.
    let rel = number(&r.stdout, "x.exr", "rel_mse");
    assert!((rel - 1.0 / 1.01 / 12.0).abs() < 1e-7, "{rel}");
}
