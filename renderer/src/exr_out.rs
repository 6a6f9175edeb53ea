//! Linear half-float RGBA frames, with the AOVs asked for, as EXR, written under a
//! temporary name and renamed so that no partial file is ever left under the final name.

use std::path::{Path, PathBuf};

use exr::prelude::*;

use crate::Frame;

/// The temporary name a frame is written to before the rename.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

pub fn write_exr_atomic(path: &Path, frame: &Frame) -> std::io::Result<()> {
    write_exr_atomic_with(path, frame, &[])
}

/// `write_exr_atomic` with text attributes in the header (name, value), such as what
/// the frame was rendered with.
pub fn write_exr_atomic_with(path: &Path, frame: &Frame, attributes: &[(&str, &str)]) -> std::io::Result<()> {
    let tmp = temporary_path(path);
    let result = write_exr(&tmp, frame, attributes).and_then(|_| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn write_exr(path: &Path, frame: &Frame, attributes: &[(&str, &str)]) -> std::io::Result<()> {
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
    write_planes(path, (frame.width, frame.height), planes, attributes)
}

/// One channel of an image, rows top to bottom.
pub enum Plane {
    F16(Vec<half::f16>),
    F32(Vec<f32>),
}

/// Named channels of a `size` image as an EXR, under a temporary name and renamed.
pub fn write_planes_atomic(path: &Path, size: (u32, u32), planes: Vec<(String, Plane)>) -> std::io::Result<()> {
    let tmp = temporary_path(path);
    let result = write_planes(&tmp, size, planes, &[]).and_then(|_| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn write_planes(
    path: &Path,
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
    Image::from_layer(layer).write().non_parallel().to_file(path).map_err(|e| match e {
        exr::error::Error::Io(io) => io,
        other => std::io::Error::other(other.to_string()),
    })
}
