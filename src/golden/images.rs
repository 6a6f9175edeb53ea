//! Reading EXRs back: the scan for NaN, infinite and negative texels, the pixel-for-pixel
//! comparison bless uses (both over every layer and channel), and the sRGB PNGs of the
//! report (through the importer's one RGBA reader).

use std::path::Path;

use serde::Serialize;

/// Texels with a NaN, an infinity or (in colour channels) a negative value.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct BadTexels {
    pub nan: u64,
    pub infinite: u64,
    pub negative: u64,
    /// Texels with any of the three.
    pub texels: u64,
}

/// Colour channels must be >= 0 and finite; data AOVs (normals, positions, depth,
/// motion) may be negative, and depth may be infinite; nothing may be NaN.
fn is_colour_channel(layer: Option<&str>, channel: &str) -> bool {
    let full = format!("{}.{channel}", layer.unwrap_or("")).to_ascii_lowercase();
    !["normal", "position", "depth", "motion", ".z", ".p."].iter().any(|k| full.contains(k))
}

/// Scans every layer and channel of an EXR.
pub fn scan_exr(path: &Path) -> Result<BadTexels, String> {
    use exr::prelude::*;
    let image = read_all_flat_layers_from_file(path).map_err(|e| e.to_string())?;
    let mut bad = BadTexels::default();
    for layer in &image.layer_data {
        let n = layer.size.area();
        let mut flagged = vec![false; n];
        let lname = layer.attributes.layer_name.as_ref().map(|t| t.to_string());
        for ch in &layer.channel_data.list {
            let colour = is_colour_channel(lname.as_deref(), &ch.name.to_string());
            let mut visit = |i: usize, v: f32| {
                let (is_nan, is_inf, is_neg) = (v.is_nan(), v.is_infinite() && colour, colour && v < 0.0);
                bad.nan += is_nan as u64;
                bad.infinite += is_inf as u64;
                bad.negative += (is_neg && !is_inf) as u64;
                if is_nan || is_inf || is_neg {
                    flagged[i] = true;
                }
            };
            match &ch.sample_data {
                FlatSamples::F16(v) => v.iter().enumerate().for_each(|(i, s)| visit(i, s.to_f32())),
                FlatSamples::F32(v) => v.iter().enumerate().for_each(|(i, &s)| visit(i, s)),
                FlatSamples::U32(_) => {}
            }
        }
        bad.texels += flagged.iter().filter(|&&b| b).count() as u64;
    }
    Ok(bad)
}

/// Whether two EXRs hold the same layers, channels and samples (their bytes may still
/// differ: the exr crate may write blocks in another order).
pub(super) fn same_pixels(a: &Path, b: &Path) -> bool {
    use exr::prelude::*;
    let (Ok(a), Ok(b)) = (read_all_flat_layers_from_file(a), read_all_flat_layers_from_file(b)) else {
        return false;
    };
    a.layer_data.len() == b.layer_data.len()
        && a.layer_data.iter().zip(&b.layer_data).all(|(la, lb)| {
            la.size == lb.size
                && la.attributes.layer_name == lb.attributes.layer_name
                && la.channel_data.list.len() == lb.channel_data.list.len()
                && la.channel_data.list.iter().zip(&lb.channel_data.list).all(|(ca, cb)| {
                    ca.name == cb.name
                        && match (&ca.sample_data, &cb.sample_data) {
                            (FlatSamples::F16(x), FlatSamples::F16(y)) => {
                                x.iter().map(|v| v.to_bits()).eq(y.iter().map(|v| v.to_bits()))
                            }
                            (FlatSamples::F32(x), FlatSamples::F32(y)) => {
                                x.iter().map(|v| v.to_bits()).eq(y.iter().map(|v| v.to_bits()))
                            }
                            (FlatSamples::U32(x), FlatSamples::U32(y)) => x == y,
                            _ => false,
                        }
                })
        })
}

/// Converts an EXR's first RGB(A) layer to an sRGB PNG (clamped to [0, 1], `gain` first).
pub fn exr_to_png(exr_path: &Path, png_path: &Path, gain: f32) -> Result<(), String> {
    let bytes = std::fs::read(exr_path).map_err(|e| format!("{}: {e}", exr_path.display()))?;
    let image = lacquer_importer::decode_exr(&bytes).map_err(|e| format!("{}: {e}", exr_path.display()))?;
    let img = image::RgbImage::from_fn(image.width, image.height, |x, y| {
        let p = image.pixels[(y * image.width + x) as usize];
        image::Rgb([p[0], p[1], p[2]].map(|c| lacquer_importer::srgb_encode(c * gain)))
    });
    if let Some(dir) = png_path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    img.save(png_path).map_err(|e| format!("{}: {e}", png_path.display()))
}

// ---------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scan_counts_bad_texels_and_spares_data_channels() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.exr");
        exr::prelude::write_rgba_file(&p, 4, 2, |x, y| match (x, y) {
            (0, 0) => (f32::NAN, 0.0, 0.0, 1.0),
            (1, 0) => (f32::INFINITY, 0.0, -1.0, 1.0),
            (2, 1) => (0.5, -0.25, 0.5, 1.0),
            _ => (0.5, 0.5, 0.5, 1.0),
        })
        .unwrap();
        let bad = scan_exr(&p).unwrap();
        assert_eq!(bad, BadTexels { nan: 1, infinite: 1, negative: 2, texels: 3 });
        assert!(!is_colour_channel(Some("normal"), "R"));
        assert!(!is_colour_channel(None, "depth.Z"));
        assert!(is_colour_channel(None, "G"));
        assert!(is_colour_channel(Some("albedo"), "B"));
        let png = dir.path().join("x/bad.png");
        exr_to_png(&p, &png, 1.0).unwrap();
        let img = image::open(&png).unwrap().to_rgb8();
        assert_eq!(img.get_pixel(3, 1).0, [188, 188, 188]);
        assert_eq!(img.get_pixel(0, 0).0, [0, 0, 0]);
    }
}
