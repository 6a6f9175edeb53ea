//! Limits every stage that decodes an image applies before it allocates for it (the importer's
//! textures, the renderer's environment): a header can claim any size, and decoders allocate
//! from the header before reading a pixel.

/// The largest width or height of an image.
pub const MAX_IMAGE_DIMENSION: u64 = 16384;
/// The most pixels in one image: 64 Mi, 1 GiB as the RGBA f32 texels it is decoded to.
pub const MAX_IMAGE_PIXELS: u64 = 1 << 26;

/// Whether an image of `width` x `height` (from its header) may be decoded; the error says
/// which limit it breaks.
pub fn check_image_size(width: u64, height: u64) -> Result<(), String> {
    if width == 0 || height == 0 {
        return Err(format!("its header declares {width}x{height} pixels"));
    }
    if width > MAX_IMAGE_DIMENSION || height > MAX_IMAGE_DIMENSION {
        return Err(format!(
            "its header declares {width}x{height} pixels, over the limit of {MAX_IMAGE_DIMENSION} on a side (refused before decoding)"
        ));
    }
    if width * height > MAX_IMAGE_PIXELS {
        return Err(format!(
            "its header declares {width}x{height} pixels, over the limit of {MAX_IMAGE_PIXELS} pixels (refused before decoding)"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_at_and_over_the_limits() {
        assert!(check_image_size(16384, 4096).is_ok());
        assert!(check_image_size(8192, 8192).is_ok());
        assert!(check_image_size(16385, 1).unwrap_err().contains("16384 on a side"));
        assert!(check_image_size(16384, 8192).unwrap_err().contains("67108864 pixels"));
        assert!(check_image_size(0, 5).is_err());
        assert!(check_image_size(u32::MAX as u64, u32::MAX as u64).is_err());
    }
}
