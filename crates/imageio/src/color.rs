//! The sRGB transfer functions (IEC 61966-2-1): the piecewise curve with a linear toe, not the
//! 2.2 gamma approximation, so that an 8-bit texture decodes to the values Mitsuba 3 uses.

/// Linear value → sRGB-encoded value (the OETF), for inputs in [0, 1].
pub fn linear_to_srgb(x: f32) -> f32 {
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// sRGB-encoded value → linear value (the inverse of [`linear_to_srgb`]).
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Lookup table for 8-bit sRGB decoding (256 entries); built per call site since it is cheap.
pub(crate) fn srgb8_table() -> [f32; 256] {
    let mut t = [0.0f32; 256];
    for (i, v) in t.iter_mut().enumerate() {
        *v = srgb_to_linear(i as f32 / 255.0);
    }
    t
}

/// Linear float → 8-bit sRGB code with clamping; NaN maps to 0.
pub(crate) fn encode_srgb8(x: f32) -> u8 {
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    (linear_to_srgb(x) * 255.0 + 0.5).floor() as u8
}
