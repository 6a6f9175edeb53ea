//! Linear half-float RGBA frames, with the AOVs asked for, encoded as EXR into any
//! seekable writer (the CLI owns the files and writes them atomically).

use std::io::{Seek, Write};

use exr::prelude::*;

use crate::Frame;

/// Writes `frame` (number `number` of its turntable) as a scan-line, ZIP-compressed EXR:
/// R G B A (half float), then the AOVs asked for, N.X N.Y N.Z (half) and Z (float). The
/// header has OpenEXR's standard `worldToCamera` and `worldToNDC` (m44f; NDC as wgpu's:
/// x and y -1 to 1, y up, depth 0 to 1), `frame` (int) and `attributes` (name, text
/// value), such as the asset and what the frame was rendered with.
pub fn write_exr(w: impl Write + Seek, frame: &Frame, number: u32, attributes: &[(&str, &str)]) -> std::io::Result<()> {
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
    let mut header = text_attributes(attributes);
    header.world_to_camera = Some(imath_matrix(frame.view.world_to_camera));
    header.world_to_normalized_device = Some(imath_matrix(frame.view.view_proj));
    header.other.insert(Text::from(FRAME_ATTRIBUTE), AttributeValue::I32(i32::try_from(number).unwrap_or(i32::MAX)));
    write_layer(w, (frame.width, frame.height), planes, header)
}

/// The header attribute with a frame's number in its turntable.
pub const FRAME_ATTRIBUTE: &str = "frame";

/// What every file names as its `software`.
pub fn software() -> String {
    format!("Lacquer {}", env!("CARGO_PKG_VERSION"))
}

/// A glam matrix (column vectors, p' = M p) as OpenEXR's M44f (Imath: row vectors,
/// p' = p M, rows in order): the same sixteen numbers, glam's columns being Imath's rows.
pub fn imath_matrix(m: glam::Mat4) -> attribute::Matrix4x4 {
    m.to_cols_array()
}

fn text_attributes(attributes: &[(&str, &str)]) -> LayerAttributes {
    let mut header = LayerAttributes::default();
    for (name, value) in attributes {
        header.other.insert(Text::from(*name), AttributeValue::Text(Text::from(*value)));
    }
    header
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
    write_layer(w, size, planes, text_attributes(attributes))
}

fn write_layer(
    w: impl Write + Seek,
    size: (u32, u32),
    planes: Vec<(String, Plane)>,
    mut header: LayerAttributes,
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
    header.software_name = Some(Text::from(software().as_str()));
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

    #[test]
    fn a_frame_states_its_view_number_and_software() {
        let bounds = ([-1.0, 0.0, -2.0], [1.0, 1.5, 0.5]);
        let view = lacquer_schema::camera::turntable_view(bounds, 5, 36, 2.0);
        let frame = Frame { width: 2, height: 1, rgba: vec![half::f16::ONE; 8], aovs: Default::default(), view };
        let mut bytes = std::io::Cursor::new(Vec::new());
        write_exr(&mut bytes, &frame, 5, &[("asset", "teapot.usd")]).unwrap();
        let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes.into_inner()), false).unwrap();
        let h = &meta.headers[0].own_attributes;
        let (to_camera, to_ndc) =
            (h.world_to_camera.expect("worldToCamera"), h.world_to_normalized_device.expect("worldToNDC"));
        // Imath's convention, row vector times matrix: p' = p M with M's rows in order.
        let imath = |m: &[f32; 16], p: [f32; 3]| -> [f32; 4] {
            std::array::from_fn(|j| p[0] * m[j] + p[1] * m[4 + j] + p[2] * m[8 + j] + m[12 + j])
        };
        let p = glam::Vec3::new(0.3, 0.7, -0.4);
        let c = imath(&to_camera, p.to_array());
        assert!(glam::Vec4::from(c).abs_diff_eq(view.world_to_camera * p.extend(1.0), 1e-5), "{c:?}");
        // The bounds' centre is straight ahead, in the middle of the frame.
        let centre = imath(&to_camera, [0.0, 0.75, -0.75]);
        assert!(centre[0].abs() < 1e-4 && centre[1].abs() < 1e-4 && centre[2] < 0.0, "{centre:?}");
        let n = imath(&to_ndc, [0.0, 0.75, -0.75]);
        assert!((n[0] / n[3]).abs() < 1e-4 && (n[1] / n[3]).abs() < 1e-4 && (0.0..1.0).contains(&(n[2] / n[3])), "{n:?}");
        assert!(matches!(h.other.get(&Text::from(FRAME_ATTRIBUTE)), Some(AttributeValue::I32(5))));
        assert!(matches!(h.other.get(&Text::from("asset")), Some(AttributeValue::Text(t)) if t == "teapot.usd"));
        assert_eq!(h.software_name.as_ref().map(|t| t.to_string()), Some(software()));
        assert!(software().starts_with("Lacquer "));
    }
}
