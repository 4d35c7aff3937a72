//! Spectra given in scene files and their conversion to linear sRGB (Rec. 709 primaries), done
//! exactly the way Mitsuba 3 (v3.9.1) does it in its RGB variants.
//!
//! A `<spectrum>` is either one value (uniform) or a list of `wavelength:value` pairs (nm), linearly
//! interpolated between the given wavelengths and zero outside them. Mitsuba converts it when a plugin
//! queries the property, and the rule depends on how the plugin queries it ([`ColorUse`]):
//!
//! * wavelength list: `xyz = Σ_i cmf(λ_i) · s(λ_i) · w(λ_i) · (470 nm / 1000) / 106.7502593994140625`
//!   over the 1000 points `λ_i = 360 + 470 · i / 999` nm that lie inside the given range, with the CIE
//!   1931 2° colour matching functions `cmf` linearly interpolated from a 5 nm table; `w(λ)` is the CIE
//!   D65 illuminant normalised by 1/98.99741751876255 for reflectance-like (non-emitter) queries and
//!   1 for emitter queries. Then `rgb = M_xyz→sRGB · xyz`. Reflectances are clamped to [0, 1];
//!   unbounded and emitted quantities are only clamped below at 0.
//! * uniform value `v`: `v` for non-emitters; `v · M_xyz→sRGB · (1, 1, 1)` for emitters (Mitsuba does
//!   this so that RGB variants match spectral ones, where a flat emission spectrum is not white in
//!   sRGB's D65 white point).
//!
//! These rules were read from Mitsuba 3's `Properties::get_texture_impl` and `spectrum_list_to_srgb`
//! and verified numerically against `mitsuba==3.9.1` (see the tests in this module).

use crate::cie_data::{CIE_X, CIE_Y, CIE_Z, D65};

/// How a colour-valued property is used, which selects the spectrum→RGB conversion rule. Mirrors
/// Mitsuba's `get_texture` / `get_unbounded_texture` / `get_emission_texture`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorUse {
    /// A reflectance or albedo: bounded to [0, 1], integrated against D65.
    Reflectance,
    /// An unbounded non-emissive quantity (e.g. conductor `eta`, `k`): integrated against D65,
    /// clamped only below.
    Unbounded,
    /// Emitted radiance / intensity / irradiance: no D65 weighting, clamped only below; a uniform
    /// spectrum maps to `v · M·(1,1,1)`.
    Emission,
}

/// A spectrum as written in the scene file, before conversion.
#[derive(Clone, Debug, PartialEq)]
pub enum Spectrum {
    Uniform(f64),
    /// Strictly increasing wavelengths (nm), at least two, with one value each.
    Sampled {
        wavelengths: Vec<f64>,
        values: Vec<f64>,
    },
}

/// Mitsuba's `MI_CIE_Y_NORMALIZATION`.
const CIE_Y_NORMALIZATION: f64 = 1.0 / 106.7502593994140625;
/// Mitsuba's `MI_CIE_D65_NORMALIZATION`.
const CIE_D65_NORMALIZATION: f64 = 1.0 / 98.99741751876255;
const CIE_MIN: f64 = 360.0;
const CIE_MAX: f64 = 830.0;
const CIE_SAMPLES: usize = 95;

/// XYZ → linear sRGB (Rec. 709, D65 white). Mitsuba stores these coefficients as `f32` literals, so
/// they are rounded to single precision here too.
fn xyz_to_srgb(xyz: [f64; 3]) -> [f64; 3] {
    const M: [[f32; 3]; 3] = [
        [3.240479, -1.537150, -0.498535],
        [-0.969256, 1.875991, 0.041556],
        [0.055648, -0.204043, 1.057311],
    ];
    let mut out = [0.0; 3];
    for (o, row) in out.iter_mut().zip(M.iter()) {
        *o = row
            .iter()
            .zip(xyz.iter())
            .map(|(&m, &v)| m as f64 * v)
            .sum();
    }
    out
}

/// Linear interpolation in a 5 nm table as Mitsuba's `cie1931_xyz` / `cie_d65` do it.
fn lerp_table(table: &[f32; CIE_SAMPLES], i0: usize, w1: f64) -> f64 {
    (1.0 - w1) * table[i0] as f64 + w1 * table[i0 + 1] as f64
}

fn table_pos(w: f64) -> (usize, f64) {
    let t = (w - CIE_MIN) * ((CIE_SAMPLES - 1) as f64 / (CIE_MAX - CIE_MIN));
    let i0 = (t.max(0.0) as usize).min(CIE_SAMPLES - 2);
    (i0, t - i0 as f64)
}

/// Mitsuba's `spectrum_list_to_srgb(wavelengths, values, bounded, d65)`. Callers guarantee at least
/// two strictly increasing wavelengths and equal lengths.
pub fn sampled_to_srgb(wavelengths: &[f64], values: &[f64], bounded: bool, d65: bool) -> [f64; 3] {
    let n = wavelengths.len().min(values.len());
    if n < 2 {
        return [0.0; 3];
    }
    let (front, back) = (wavelengths[0], wavelengths[n - 1]);
    let mut xyz = [0.0f64; 3];
    const STEPS: usize = 1000;
    for i in 0..STEPS {
        let w = CIE_MIN + (i as f64 / (STEPS - 1) as f64) * (CIE_MAX - CIE_MIN);
        if w < front || w > back {
            continue;
        }
        // Largest index with wavelengths[idx] <= w, kept inside [0, n - 2].
        let idx = wavelengths[..n]
            .partition_point(|&x| x <= w)
            .saturating_sub(1)
            .min(n - 2);
        let (w0, w1, v0, v1) = (
            wavelengths[idx],
            wavelengths[idx + 1],
            values[idx],
            values[idx + 1],
        );
        let v = ((w - w1) * v0 + (w0 - w) * v1) / (w0 - w1);
        let (i0, f) = table_pos(w);
        let weight = if d65 {
            lerp_table(&D65, i0, f) * CIE_D65_NORMALIZATION
        } else {
            1.0
        };
        xyz[0] += lerp_table(&CIE_X, i0, f) * v * weight;
        xyz[1] += lerp_table(&CIE_Y, i0, f) * v * weight;
        xyz[2] += lerp_table(&CIE_Z, i0, f) * v * weight;
    }
    let scale = (CIE_MAX - CIE_MIN) / STEPS as f64 * CIE_Y_NORMALIZATION;
    let mut rgb = xyz_to_srgb(xyz.map(|v| v * scale));
    for c in &mut rgb {
        *c = if bounded {
            c.clamp(0.0, 1.0)
        } else {
            c.max(0.0)
        };
        if c.is_nan() {
            *c = 0.0;
        }
    }
    rgb
}

impl Spectrum {
    /// Parses a `value` attribute: one number, or `wavelength:value` pairs separated by commas and/or
    /// whitespace.
    pub fn parse(text: &str) -> Result<Spectrum, String> {
        let tokens: Vec<&str> = crate::parser::tokenize(text);
        if tokens.is_empty() {
            return Err("empty spectrum value".into());
        }
        if tokens.len() == 1 && !tokens[0].contains(':') {
            return crate::parser::parse_f64(tokens[0])
                .map(Spectrum::Uniform)
                .ok_or_else(|| {
                    format!("could not parse uniform spectrum value \"{}\"", tokens[0])
                });
        }
        let mut wavelengths = Vec::with_capacity(tokens.len());
        let mut values = Vec::with_capacity(tokens.len());
        for tok in tokens {
            let mut parts = tok.split(':');
            let (Some(a), Some(b), None) = (parts.next(), parts.next(), parts.next()) else {
                return Err(format!(
                    "invalid spectrum entry \"{tok}\" (expected wavelength:value pairs)"
                ));
            };
            match (crate::parser::parse_f64(a), crate::parser::parse_f64(b)) {
                (Some(w), Some(v)) => {
                    wavelengths.push(w);
                    values.push(v);
                }
                _ => return Err(format!("could not parse wavelength:value pair \"{tok}\"")),
            }
        }
        Spectrum::sampled(wavelengths, values)
    }

    /// Parses the text of a `.spd` file: one `wavelength value` pair per line, `#` comments.
    pub fn parse_spd(text: &str) -> Result<Spectrum, String> {
        let mut wavelengths = Vec::new();
        let mut values = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let mut it = line.split_whitespace();
            let w = it.next().and_then(crate::parser::parse_f64);
            let v = it.next().and_then(crate::parser::parse_f64);
            match (w, v, it.next()) {
                (Some(w), Some(v), None) => {
                    wavelengths.push(w);
                    values.push(v);
                }
                _ => {
                    return Err(format!(
                        "line {}: expected \"wavelength value\", found \"{line}\"",
                        i + 1
                    ))
                }
            }
        }
        Spectrum::sampled(wavelengths, values)
    }

    fn sampled(wavelengths: Vec<f64>, values: Vec<f64>) -> Result<Spectrum, String> {
        if wavelengths.len() < 2 {
            return Err("a sampled spectrum needs at least two wavelength:value pairs".into());
        }
        if wavelengths.iter().any(|w| !w.is_finite()) || values.iter().any(|v| !v.is_finite()) {
            return Err("spectrum wavelengths and values must be finite".into());
        }
        if wavelengths.windows(2).any(|p| p[1] <= p[0]) {
            return Err("spectrum wavelengths must be strictly increasing".into());
        }
        Ok(Spectrum::Sampled {
            wavelengths,
            values,
        })
    }

    /// Linear sRGB value Mitsuba's RGB variants use for this spectrum when queried as `usage`.
    pub fn to_rgb(&self, usage: ColorUse) -> [f64; 3] {
        match self {
            Spectrum::Uniform(v) => match usage {
                ColorUse::Emission => xyz_to_srgb([1.0; 3]).map(|c| c * v),
                _ => [*v; 3],
            },
            Spectrum::Sampled {
                wavelengths,
                values,
            } => {
                let bounded = usage == ColorUse::Reflectance;
                let d65 = usage != ColorUse::Emission;
                sampled_to_srgb(wavelengths, values, bounded, d65)
            }
        }
    }

    /// The value of a uniform spectrum, if it is one.
    pub fn uniform_value(&self) -> Option<f64> {
        match self {
            Spectrum::Uniform(v) => Some(*v),
            Spectrum::Sampled { .. } => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative comparison with the tolerance asked for (1e-4 relative, with an absolute floor for
    /// values near zero).
    fn assert_rgb(got: [f64; 3], want: [f64; 3]) {
        for i in 0..3 {
            let tol = 1e-4 * want[i].abs().max(1e-3);
            assert!(
                (got[i] - want[i]).abs() <= tol,
                "component {i}: got {got:?}, want {want:?}"
            );
        }
    }

    // Reference values: Mitsuba 3.9.1 (`pip install mitsuba==3.9.1`), variant scalar_rgb. The XML
    // fragments were loaded with `mi.load_string` and the converted values read with `mi.traverse`
    // (`<bsdf id>.reflectance.value`, `<emitter>.radiance.value`, conductor `eta.value`/`k.value`),
    // printed as Python floats. The spectra are those of the Mitsuba Cornell box
    // (scenes/mitsuba3-cbox/fragments/bsdfs-spectral.xml).

    #[test]
    fn cbox_reflectance_spectra_match_mitsuba() {
        let red = "400:0.04, 404:0.046, 408:0.048, 412:0.053, 416:0.049, 420:0.05, 424:0.053, 428:0.055, 432:0.057, 436:0.056, 440:0.059, 444:0.057, 448:0.061, 452:0.061, 456:0.06, 460:0.062, 464:0.062, 468:0.062, 472:0.061, 476:0.062, 480:0.06, 484:0.059, 488:0.057, 492:0.058, 496:0.058, 500:0.058, 504:0.056, 508:0.055, 512:0.056, 516:0.059, 520:0.057, 524:0.055, 528:0.059, 532:0.059, 536:0.058, 540:0.059, 544:0.061, 548:0.061, 552:0.063, 556:0.063, 560:0.067, 564:0.068, 568:0.072, 572:0.08, 576:0.09, 580:0.099, 584:0.124, 588:0.154, 592:0.192, 596:0.255, 600:0.287, 604:0.349, 608:0.402, 612:0.443, 616:0.487, 620:0.513, 624:0.558, 628:0.584, 632:0.62, 636:0.606, 640:0.609, 644:0.651, 648:0.612, 652:0.61, 656:0.65, 660:0.638, 664:0.627, 668:0.62, 672:0.63, 676:0.628, 680:0.642, 684:0.639, 688:0.657, 692:0.639, 696:0.635, 700:0.642";
        let s = Spectrum::parse(red).unwrap();
        assert_rgb(
            s.to_rgb(ColorUse::Reflectance),
            [
                0.49132004380226135,
                0.04922810569405556,
                0.05092189833521843,
            ],
        );
        let light = Spectrum::parse("400:0.78, 500:0.78, 600:0.78, 700:0.78").unwrap();
        assert_rgb(
            light.to_rgb(ColorUse::Reflectance),
            [0.7763667702674866, 0.7798100113868713, 0.776029109954834],
        );
    }

    #[test]
    fn emission_spectrum_matches_mitsuba() {
        let s = Spectrum::parse("400:0, 500:8, 600:15.6, 700:18.4").unwrap();
        assert_rgb(
            s.to_rgb(ColorUse::Emission),
            [20.71083641052246, 10.854634284973145, 2.7711520195007324],
        );
        // Uniform emission 2.0 -> 2 * M * (1,1,1); Mitsuba printed [2.40959, 1.89658, 1.81783].
        assert_rgb(
            Spectrum::Uniform(2.0).to_rgb(ColorUse::Emission),
            [2.40959, 1.89658, 1.81783],
        );
        assert_eq!(
            Spectrum::Uniform(0.5).to_rgb(ColorUse::Reflectance),
            [0.5; 3]
        );
    }

    #[test]
    fn unbounded_spectrum_matches_mitsuba() {
        // <bsdf type="roughconductor"> with eta/k spectra (get_unbounded_texture in Mitsuba).
        let eta = Spectrum::parse("400:0.2, 550:0.5, 700:1.8").unwrap();
        assert_rgb(
            eta.to_rgb(ColorUse::Unbounded),
            [1.2289421558380127, 0.5101757049560547, 0.2665793299674988],
        );
        let k = Spectrum::parse("400:4.1, 550:3.2, 700:2.9").unwrap();
        assert_rgb(
            k.to_rgb(ColorUse::Unbounded),
            [2.9618663787841797, 3.2559919357299805, 3.8258349895477295],
        );
    }

    #[test]
    fn bounded_clamps_and_unbounded_does_not() {
        // Mitsuba: spectrum_list_to_srgb([400,500,600,700],[0,8,15.6,18.4], bounded=True, d65=True)
        // clamps to [1, 1, 1]; with bounded=False, d65=False it gives [20.7108, 10.8546, 2.77115].
        let w = [400.0, 500.0, 600.0, 700.0];
        let v = [0.0, 8.0, 15.6, 18.4];
        assert_eq!(sampled_to_srgb(&w, &v, true, true), [1.0, 1.0, 1.0]);
        // Mitsuba: spectrum_list_to_srgb(w, [0.04,0.2,0.3,0.6], True, True) = [0.381015, 0.242061,
        // 0.108929]; with d65=False: [0.450031, 0.229891, 0.0946266].
        let r = [0.04, 0.2, 0.3, 0.6];
        assert_rgb(
            sampled_to_srgb(&w, &r, true, true),
            [0.381015, 0.242061, 0.108929],
        );
        assert_rgb(
            sampled_to_srgb(&w, &r, true, false),
            [0.450031, 0.229891, 0.0946266],
        );
    }

    #[test]
    fn parse_errors() {
        assert!(Spectrum::parse("abc").is_err());
        assert!(Spectrum::parse("400:0.1").is_err());
        assert!(Spectrum::parse("500:0.1, 400:0.2").is_err());
        assert!(Spectrum::parse("400:0.1:3, 500:1").is_err());
        assert!(Spectrum::parse("").is_err());
        assert_eq!(Spectrum::parse(" 0.25 ").unwrap(), Spectrum::Uniform(0.25));
        let spd = Spectrum::parse_spd("# comment\n400 0.5\n\n500 0.25\n").unwrap();
        assert_eq!(
            spd,
            Spectrum::Sampled {
                wavelengths: vec![400.0, 500.0],
                values: vec![0.5, 0.25]
            }
        );
        assert!(Spectrum::parse_spd("400 0.5 7\n500 1\n").is_err());
    }
}
