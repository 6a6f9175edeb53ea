//! Linear half-float RGBA frames, with the AOVs asked for, encoded as EXR into any
//! seekable writer (the CLI owns the files and writes them atomically).

use std::io::{Seek, Write};

use exr::prelude::*;

use crate::Frame;

/// Writes `frame` as a scan-line, ZIP-compressed EXR: R G B A (half float), then the
/// AOVs asked for, N.X N.Y N.Z (half) and Z (float); `attributes` (name, text value) go
/// in the header, such as what the frame was rendered with.
pub fn write_exr(w: impl Write + Seek, frame: &Frame, attributes: &[(&str, &str)]) -> std::io::Result<()> {
    let texels = (frame.width * frame.height) as usize;
    let plane = |v: &[half::f16], c: usize| Plane::F16((0..texels).map(|i| v[i * 4 + c]).collect());
    let mut planes: Vec<(String, Plane)> =
        ["R", "G", "B", "A"].iter().enumerate().map(|(c, name)| (name.to_string(), plane(&frame.rgba, c))).collect();
    if let Some(n) = &frame.aovs.normal {
        planes.extend(["N.X", "N.Y", "N.Z"].iter().enumerate().map(|(c, name)| (name.to_string(), plane(n, c))));
    }
    if let Some(z) = &frame.aovs.depth {
        planes.push(("Z".into(), Plane::F32(z.clone())));
    }
    write_planes(w, (frame.width, frame.height), planes, attributes)
}

/// The rendering and output space, stated in every file as OpenEXR's standard
/// `chromaticities` attribute: linear Rec.709 / sRGB primaries, D65 white.
pub fn rendering_chromaticities() -> attribute::Chromaticities {
    let c = &lacquer_schema::color::REC709;
    let v = |xy: [f64; 2]| Vec2(xy[0] as f32, xy[1] as f32);
    attribute::Chromaticities { red: v(c.red), green: v(c.green), blue: v(c.blue), white: v(c.white) }
}

/// One channel of an image, rows top to bottom.
pub enum Plane {
    F16(Vec<half::f16>),
    F32(Vec<f32>),
}

/// Named channels of a `size` image (rows top to bottom) as an EXR.
pub fn write_planes(
    w: impl Write + Seek,
    size: (u32, u32),
    planes: Vec<(String, Plane)>,
    attributes: &[(&str, &str)],
) -> std::io::Result<()> {
    let channels: Vec<AnyChannel<FlatSamples>> = planes
        .into_iter()
        .map(|(name, p)| {
            let samples = match p {
                Plane::F16(v) => FlatSamples::F16(v),
                Plane::F32(v) => FlatSamples::F32(v),
            };
            AnyChannel::new(name.as_str(), samples)
        })
        .collect();
    // Scan lines and ZIP: small goldens, and fast enough not to hold the turntable back.
    let encoding = Encoding { compression: Compression::ZIP16, blocks: Blocks::ScanLines, line_order: LineOrder::Increasing };
    let size = (size.0 as usize, size.1 as usize);
    let mut header = LayerAttributes::default();
    for (name, value) in attributes {
        header.other.insert(Text::from(*name), AttributeValue::Text(Text::from(*value)));
    }
    let layer = Layer::new(size, header, encoding, AnyChannels::sort(SmallVec::from_vec(channels)));
    let mut image = Image::from_layer(layer);
    image.attributes.chromaticities = Some(rendering_chromaticities());
    image.write().non_parallel().to_buffered(w).map_err(|e| match e {
        exr::error::Error::Io(io) => io,
        other => std::io::Error::other(other.to_string()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_file_states_rec709_chromaticities() {
        let mut bytes = std::io::Cursor::new(Vec::new());
        write_planes(&mut bytes, (2, 1), vec![("R".into(), Plane::F16(vec![half::f16::ONE; 2]))], &[]).unwrap();
        let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes.into_inner()), false).unwrap();
        let c = meta.headers[0].shared_attributes.chromaticities.expect("chromaticities in the header");
        assert_eq!(
            (c.red, c.green, c.blue, c.white),
            (Vec2(0.64, 0.33), Vec2(0.30, 0.60), Vec2(0.15, 0.06), Vec2(0.3127, 0.3290))
        );
    }
}
