//! The environment map: an equirectangular `.hdr` or `.exr` (`render --env`, a USD dome
//! light's texture) decoded here, under the file-access policy and the image limits, and
//! handed to the renderers as data (`lacquer_schema::environment::EnvironmentSource::Image`).

use std::path::Path;

use lacquer_schema::environment::{equirect_from_pixels, Equirect};

use crate::ImportError;

/// Reads and decodes the environment at `path` (a file the user named, or a dome texture
/// the importer already checked against the asset's policy: the regular-file rule applies
/// here), through the importer's one EXR reader and its raster decoder, each checking the
/// header's size against `lacquer_schema::limits` before allocating.
pub fn load_environment(path: &Path) -> Result<Equirect, ImportError> {
    let file = path.display().to_string();
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    let image_err = |problem: String| ImportError::Image { file: file.clone(), what: "the environment".into(), problem };
    if ext != "exr" && ext != "hdr" {
        return Err(image_err("an environment must be an equirectangular .hdr or .exr".into()));
    }
    // Named by the user: the regular-file rule; the image limits bound what is decoded.
    let bytes =
        crate::access::read_named(path, u64::MAX, "").map_err(|r| ImportError::from_named(&file, "the environment", r))?;
    let decoded = if ext == "exr" {
        crate::textures::decode_exr(&bytes).map_err(image_err)?
    } else {
        crate::textures::decode_raster(&bytes, Some(image::ImageFormat::Hdr), &|_, _| Ok(()))
            .map_err(|e| image_err(format!("not a readable Radiance HDR: {e}")))?
    };
    equirect_from_pixels(decoded.width as usize, decoded.height as usize, decoded.pixels).map_err(image_err)
}
