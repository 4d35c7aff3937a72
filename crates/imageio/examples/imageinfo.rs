//! Prints size, channels, per-channel means and read time of image files (a manual check tool):
//! `cargo run -p bslc-imageio --example imageinfo -- FILE...`. With `--bench-write`, times
//! writing a 1920x1080 image with 12 channels as EXR, PNG and PFM into the system temp dir.

use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--bench-write") {
        let (w, h) = (1920, 1080);
        let rgb: Vec<f32> = (0..w * h * 3)
            .map(|i| ((i * 7919) % 1000) as f32 / 250.0)
            .collect();
        let mut img = bslc_imageio::Image::rgb(w, h, rgb.clone());
        for aov in ["albedo", "nn", "pos"] {
            img.add_channels(aov, &rgb);
        }
        let meta = [("spp".to_string(), "64".to_string())];
        for ext in ["exr", "png", "pfm"] {
            let p = std::env::temp_dir().join(format!("bslc-bench.{ext}"));
            let t = Instant::now();
            if let Err(e) = bslc_imageio::write_image(&p, &img, &meta, 0.0) {
                eprintln!("{e}");
            }
            let size = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            println!(
                "write {ext}: {:.1} ms, {size} bytes",
                t.elapsed().as_secs_f64() * 1e3
            );
            let _ = std::fs::remove_file(&p);
        }
        return;
    }
    for path in &args {
        let t = Instant::now();
        match bslc_imageio::read_image(path) {
            Ok(img) => {
                let ms = t.elapsed().as_secs_f64() * 1e3;
                let chans: Vec<String> = img
                    .channels
                    .iter()
                    .map(|c| {
                        let mean = c.data.iter().map(|&v| v as f64).sum::<f64>()
                            / c.data.len().max(1) as f64;
                        format!("{}={mean:.5}", c.name)
                    })
                    .collect();
                println!(
                    "{path}: {}x{} [{}] {ms:.1} ms",
                    img.width,
                    img.height,
                    chans.join(" ")
                );
            }
            Err(e) => println!("{e}"),
        }
    }
}
