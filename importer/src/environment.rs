//! The environment map: an equirectangular image (`render --env`, a USD dome light's
//! texture, a file or inside its .usdz) decoded here, under the file-access policy and the
//! image limits, and handed to the renderers as data
//! (`lacquer_schema::environment::EnvironmentSource::Image`).

use std::path::Path;
use std::sync::Arc;

use lacquer_schema::environment::{equirect_from_pixels, AssetEnvironment, EnvironmentImage, EnvironmentSource, Equirect};
use lacquer_schema::limits::Limits;

use crate::ImportError;

/// Reads and decodes the environment at `path` (a file the user named, or a dome texture
/// the importer already checked against the asset's policy: the regular-file rule applies
/// here), its header's size checked against `limits` before decoding.
pub fn load_environment(path: &Path, limits: &Limits) -> Result<Equirect, ImportError> {
    let file = path.display().to_string();
    check_extension(path, &file)?;
    // Named by the user: the regular-file rule; the image limits bound what is decoded.
    let bytes =
        crate::access::read_named(path, u64::MAX, "").map_err(|r| ImportError::from_named(&file, "the environment", r))?;
    decode_environment(&bytes, &file, limits)
}

/// The extensions an environment may have, checked before anything is read.
fn check_extension(path: &Path, file: &str) -> Result<String, ImportError> {
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    match ext.as_str() {
        "exr" | "hdr" | "png" | "jpg" | "jpeg" => Ok(ext),
        _ => Err(image_error(file, "an environment must be an equirectangular .hdr, .exr, .png or .jpg".into())),
    }
}

fn image_error(file: &str, problem: String) -> ImportError {
    ImportError::Image { file: file.to_string(), what: "the environment".into(), problem }
}

/// Decodes an environment's bytes, named `name` (its extension picks the decoder; a
/// packaged file's name is `package.usdz[inner/file.png]`), through the importer's one EXR
/// reader and its raster decoder, each checking the header's size against `limits` (the
/// image size limits) before allocating: .hdr and .exr are linear, .png and .jpg (the
/// common dome textures) sRGB-encoded.
pub fn decode_environment(bytes: &[u8], name: &str, limits: &Limits) -> Result<Equirect, ImportError> {
    let ext = check_extension(Path::new(name.trim_end_matches(']')), name)?;
    let err = |problem: String| image_error(name, problem);
    let decoded = match ext.as_str() {
        "exr" => crate::textures::decode_exr_within(bytes, limits, &|_, _, _| Ok(())).map_err(|e| err(e.to_string()))?,
        _ => {
            let (format, what) = match ext.as_str() {
                "hdr" => (image::ImageFormat::Hdr, "Radiance HDR"),
                "png" => (image::ImageFormat::Png, "PNG"),
                _ => (image::ImageFormat::Jpeg, "JPEG"),
            };
            let mut d = crate::textures::decode_raster(bytes, Some(format), limits, &|_, _, _| Ok(()))
                .map_err(|e| err(format!("not a readable {what}: {e}")))?;
            if format != image::ImageFormat::Hdr {
                use lacquer_schema::color::srgb_to_linear;
                for p in &mut d.pixels {
                    *p = [srgb_to_linear(p[0]), srgb_to_linear(p[1]), srgb_to_linear(p[2]), p[3]];
                }
            }
            d
        }
    };
    equirect_from_pixels(decoded.width as usize, decoded.height as usize, decoded.pixels).map_err(err)
}

/// The environment an asset asks for, decoded and scaled (UsdLux: an untextured dome
/// emits its scale from every direction), under `limits`.
pub fn decode_asset_environment(env: &AssetEnvironment, limits: &Limits) -> Result<EnvironmentSource, ImportError> {
    let (source, mut image) = match &env.texture {
        None => return Ok(EnvironmentSource::Uniform(env.scale)),
        Some(EnvironmentImage::File(p)) => (p.clone(), load_environment(p, limits)?),
        Some(EnvironmentImage::Packaged(p)) => (p.name.clone().into(), decode_environment(&p.bytes, &p.name, limits)?),
    };
    if env.scale != [1.0; 3] {
        for p in &mut image.pixels {
            for (c, s) in p.iter_mut().zip(env.scale) {
                // Half-float range, as every environment is held.
                *c = (*c * s).clamp(0.0, 65000.0);
            }
        }
    }
    Ok(EnvironmentSource::Image { source, image: Arc::new(image) })
}
