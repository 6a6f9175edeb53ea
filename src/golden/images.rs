//! Reading EXRs back: the scan for NaN, infinite and negative texels, the pixel-for-pixel
//! comparison bless uses (both over every layer and channel), and the sRGB PNGs of the
//! report (through the importer's one RGBA reader).

use std::path::Path;

use serde::Serialize;

/// Texels with a NaN, an infinity or (in colour channels) a negative value.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct BadTexels {
    pub nan: u64,
    pub infinite: u64,
    pub negative: u64,
    /// Texels with any of the three.
    pub texels: u64,
    /// The first bad value, in the order texels are stored (rows top to bottom).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub first: Option<BadValue>,
}

/// Where a bad value is.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BadValue {
    pub x: usize,
    pub y: usize,
    /// The full channel name ("R", "N.X").
    pub channel: String,
    pub value: f32,
}

impl BadTexels {
    /// "3 texels of {what} hold NaN (1), infinite (1) or negative (2) values; the first
    /// at pixel (0, 0), channel R: NaN".
    pub fn describe(&self, what: &str) -> String {
        let first = self
            .first
            .as_ref()
            .map_or(String::new(), |b| format!("; the first at pixel ({}, {}), channel {}: {}", b.x, b.y, b.channel, b.value));
        format!(
            "{} texels of {what} hold NaN ({}), infinite ({}) or negative ({}) values{first}",
            self.texels, self.nan, self.infinite, self.negative
        )
    }
}

/// Colour channels, by the exact names OpenEXR gives them (`R`, `G`, `B`, `A`, alone or
/// as a layer's: `diffuse.R`), must be finite and >= 0. Every other channel is data
/// (`N.X`, `Z`, positions, motion): negative values are legal there, and depth is
/// infinite where nothing is hit; nothing may be NaN.
fn is_colour_channel(channel: &str) -> bool {
    matches!(channel.rsplit('.').next(), Some("R" | "G" | "B" | "A"))
}

/// Scans every layer and channel of an EXR.
pub fn scan_exr(path: &Path) -> Result<BadTexels, String> {
    use exr::prelude::*;
    let image = read_all_flat_layers_from_file(path).map_err(|e| e.to_string())?;
    let mut bad = BadTexels::default();
    for layer in &image.layer_data {
        let n = layer.size.area();
        let width = layer.size.width().max(1);
        let mut flagged = vec![false; n];
        let lname = layer.attributes.layer_name.as_ref().map(|t| t.to_string());
        for ch in &layer.channel_data.list {
            let full = match &lname {
                Some(l) => format!("{l}.{}", ch.name),
                None => ch.name.to_string(),
            };
            let colour = is_colour_channel(&full);
            let mut visit = |i: usize, v: f32| {
                let (is_nan, is_inf, is_neg) = (v.is_nan(), v.is_infinite() && colour, colour && v < 0.0);
                bad.nan += is_nan as u64;
                bad.infinite += is_inf as u64;
                bad.negative += (is_neg && !is_inf) as u64;
                if is_nan || is_inf || is_neg {
                    flagged[i] = true;
                    let earlier = bad.first.as_ref().is_some_and(|b| b.y * width + b.x <= i);
                    if !earlier {
                        bad.first = Some(BadValue { x: i % width, y: i / width, channel: full.clone(), value: v });
                    }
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

/// An EXR's first RGB(A) layer (`lacquer_importer::decode_exr`, the one EXR reader):
/// width, height and linear RGB, rows top to bottom.
pub(crate) fn read_rgb(exr_path: &Path) -> Result<(usize, usize, Vec<[f32; 3]>), String> {
    let bytes = std::fs::read(exr_path).map_err(|e| format!("{}: {e}", exr_path.display()))?;
    let image = lacquer_importer::decode_exr(&bytes).map_err(|e| format!("{}: {e}", exr_path.display()))?;
    Ok((image.width as usize, image.height as usize, image.pixels.iter().map(|p| [p[0], p[1], p[2]]).collect()))
}

/// Converts an EXR's first RGB(A) layer to an sRGB PNG (clamped to [0, 1], `gain` first).
pub fn exr_to_png(exr_path: &Path, png_path: &Path, gain: f32) -> Result<(), String> {
    let (w, h, data) = read_rgb(exr_path)?;
    let img = image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
        let p = data[y as usize * w + x as usize];
        image::Rgb(p.map(|c| lacquer_importer::srgb_encode(c * gain)))
    });
    if let Some(dir) = png_path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    crate::output::write_atomic_with(png_path, |w| img.write_to(w, image::ImageFormat::Png).map_err(std::io::Error::other))
        .map_err(|e| format!("{}: {e}", png_path.display()))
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
        let first = bad.first.clone().unwrap();
        assert_eq!((first.x, first.y, first.channel.as_str()), (0, 0, "R"));
        assert!(first.value.is_nan());
        assert_eq!((bad.nan, bad.infinite, bad.negative, bad.texels), (1, 1, 2, 3));
        assert!(bad.describe("x.exr").contains("the first at pixel (0, 0), channel R: NaN"), "{}", bad.describe("x"));
        let png = dir.path().join("x/bad.png");
        exr_to_png(&p, &png, 1.0).unwrap();
        let img = image::open(&png).unwrap().to_rgb8();
        assert_eq!(img.get_pixel(3, 1).0, [188, 188, 188]);
        assert_eq!(img.get_pixel(0, 0).0, [0, 0, 0]);
    }

    #[test]
    fn colour_channels_are_r_g_b_a_by_exact_name() {
        for channel in ["R", "G", "B", "A", "albedo.B", "diffuse.R"] {
            assert!(is_colour_channel(channel), "{channel}");
        }
        // Data: the renderer's normal and depth AOVs, and names that only contain a
        // colour letter.
        for channel in ["N.X", "N.Y", "N.Z", "Z", "depth.Z", "RGB", "r", "R.X", "Red"] {
            assert!(!is_colour_channel(channel), "{channel}");
        }
    }

    /// An EXR with the renderer's channels: RGBA half, N.X N.Y N.Z half and Z float.
    fn write_aov_exr(path: &Path, n_x: f32, z: f32) {
        use exr::prelude::*;
        let size = (2, 1);
        let h = |v: f32| FlatSamples::F16(vec![half::f16::from_f32(v); 2]);
        let channels = SmallVec::from_vec(vec![
            AnyChannel::new("A", h(1.0)),
            AnyChannel::new("B", h(0.5)),
            AnyChannel::new("G", h(0.5)),
            AnyChannel::new("N.X", h(n_x)),
            AnyChannel::new("N.Y", h(0.0)),
            AnyChannel::new("N.Z", h(0.0)),
            AnyChannel::new("R", h(0.5)),
            AnyChannel::new("Z", FlatSamples::F32(vec![z; 2])),
        ]);
        let layer = Layer::new(size, LayerAttributes::default(), Encoding::FAST_LOSSLESS, AnyChannels::sort(channels));
        Image::from_layer(layer).write().to_file(path).unwrap();
    }

    #[test]
    fn negative_normals_and_infinite_depth_are_not_bad_but_nan_is() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("aov.exr");
        write_aov_exr(&p, -1.0, f32::INFINITY);
        assert_eq!(scan_exr(&p).unwrap(), BadTexels::default());
        write_aov_exr(&p, f32::NAN, 2.0);
        let bad = scan_exr(&p).unwrap();
        assert_eq!((bad.nan, bad.texels), (2, 2));
        assert_eq!(bad.first.unwrap().channel, "N.X");
    }
}
