//! Linear half-float RGBA frames as EXR, written under a temporary name and renamed so
//! that no partial file is ever left under the final name.

use std::path::{Path, PathBuf};

use exr::prelude::*;

use crate::Frame;

/// The temporary name a frame is written to before the rename.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

pub fn write_exr_atomic(path: &Path, frame: &Frame) -> std::io::Result<()> {
    let tmp = temporary_path(path);
    let result = write_exr(&tmp, frame).and_then(|_| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn write_exr(path: &Path, frame: &Frame) -> std::io::Result<()> {
    let w = frame.width as usize;
    let channels = SpecificChannels::rgba(|Vec2(x, y): Vec2<usize>| {
        let p = &frame.rgba[(y * w + x) * 4..][..4];
        (p[0], p[1], p[2], p[3])
    });
    // Scan lines and ZIP: small goldens, and fast enough not to hold the turntable back.
    let encoding = Encoding { compression: Compression::ZIP16, blocks: Blocks::ScanLines, line_order: LineOrder::Increasing };
    let image = Image::from_encoded_channels((w, frame.height as usize), encoding, channels);
    image.write().non_parallel().to_file(path).map_err(|e| match e {
        exr::error::Error::Io(io) => io,
        other => std::io::Error::other(other.to_string()),
    })
}
