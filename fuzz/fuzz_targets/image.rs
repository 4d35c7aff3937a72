//! Image reading (bslc-imageio): EXR, PNG, HDR, JPEG, PFM, BMP, through the same path-based entry
//! point the scene loader uses. The first byte picks the extension (the decoders of PNG, HDR,
//! JPEG and BMP also sniff the content, so every decoder sees every kind of input).
#![no_main]

use bslc_imageio::{read_image_with, Decode};
use libfuzzer_sys::fuzz_target;

const EXTENSIONS: [&str; 6] = ["exr", "png", "hdr", "jpg", "pfm", "bmp"];

fn ext_for(selector: u8) -> &'static str {
    EXTENSIONS[usize::from(selector) % EXTENSIONS.len()]
}

fuzz_target!(|data: &[u8]| {
    let Some((sel, bytes)) = data.split_first() else {
        return;
    };
    let ext = ext_for(*sel);
    let path = bslc_fuzz::write_file(&format!("image.{ext}"), bytes);
    let decode = if sel & 0x80 != 0 {
        Decode::Raw
    } else {
        Decode::Linear
    };
    if let Ok(img) = read_image_with(&path, decode) {
        let _ = img.validate();
        let _ = img.to_rgba_interleaved();
    }
});
