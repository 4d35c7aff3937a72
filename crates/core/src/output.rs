//! What a render hands to its user: the film as an image with its optional channels, and the
//! metadata stored with it. Shared by the command line and the Python package so that both
//! write (and return) exactly the same pixels and channel names for the same film.

use crate::film::Film;
use bslc_imageio::Image;
use std::time::Duration;

/// The film as an image: RGB, then `variance.R/G/B` (variance of the mean) if `variance`, then
/// the AOV channels under the film's names (`albedo.R`, `normal.X`, `depth.Z`, ...).
pub fn film_image(film: &Film, variance: bool) -> Image {
    let mut image = Image::rgb(film.width as usize, film.height as usize, film.image());
    if variance {
        image.add_channels("variance", &film.variance_of_mean());
    }
    for (name, data) in aov_channels(film) {
        image.add_channel(name, data);
    }
    image
}

/// The film's AOV channels, one plane per channel name, in the film's order.
pub fn aov_channels(film: &Film) -> Vec<(String, Vec<f32>)> {
    let names = &film.aov_names;
    let mut out = Vec::with_capacity(names.len());
    let mut k = 0;
    while k < names.len() {
        // Consecutive channels sharing a prefix ("albedo.R", "albedo.G", ...) are one AOV,
        // stored interleaved by the film.
        let prefix = format!("{}.", names[k].split('.').next().unwrap_or("aov"));
        let count = names[k..]
            .iter()
            .take_while(|n| n.starts_with(&prefix))
            .count()
            .max(1);
        let data = film.aov(k, count);
        for c in 0..count {
            let ch: Vec<f32> = data.iter().skip(c).step_by(count).copied().collect();
            out.push((names[k + c].clone(), ch));
        }
        k += count;
    }
    out
}

/// Metadata of a rendered image (stored as EXR string attributes).
pub fn render_metadata(
    integrator: &str,
    passes: u32,
    elapsed: Duration,
    seed: u64,
    scene: &str,
) -> Vec<(String, String)> {
    vec![
        ("integrator".to_string(), integrator.to_string()),
        ("spp".to_string(), passes.to_string()),
        (
            "render_time".to_string(),
            format!("{:.3}", elapsed.as_secs_f64()),
        ),
        ("seed".to_string(), seed.to_string()),
        ("scene".to_string(), scene.to_string()),
        (
            "renderer".to_string(),
            format!("bslc {}", env!("CARGO_PKG_VERSION")),
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::film::Filter;

    #[test]
    fn film_image_has_rgb_then_variance_then_aovs_in_film_order() {
        let names: Vec<String> = ["albedo.R", "albedo.G", "albedo.B", "depth.Z", "mask"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let film = Film::new(3, 2, Filter::Box, names.clone());
        let img = film_image(&film, true);
        let got: Vec<&str> = img.channels.iter().map(|c| c.name.as_str()).collect();
        let mut want = vec!["R", "G", "B", "variance.R", "variance.G", "variance.B"];
        want.extend(names.iter().map(|s| s.as_str()));
        assert_eq!(got, want);
        assert!(img.channels.iter().all(|c| c.data.len() == 6));
        let plain = film_image(&film, false);
        assert_eq!(plain.channels.len(), 3 + names.len());
    }

    #[test]
    fn metadata_keys_are_the_exr_attributes() {
        let m = render_metadata("bslc", 7, Duration::from_millis(1234), 5, "s.xml");
        let keys: Vec<&str> = m.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(
            keys,
            [
                "integrator",
                "spp",
                "render_time",
                "seed",
                "scene",
                "renderer"
            ]
        );
        assert_eq!(m[1].1, "7");
        assert_eq!(m[2].1, "1.234");
    }
}
