//! Linear half-float RGBA frames, with the AOVs asked for, encoded as EXR into any
//! seekable writer (the CLI owns the files and writes them atomically).

use std::io::{Seek, Write};

use exr::prelude::*;

use crate::Frame;

/// Writes `frame` as a scan-line, ZIP-compressed EXR: R G B A (half float), then the
/// AOVs asked for, N.X N.Y N.Z (half) and Z (float).
pub fn write_exr(w: impl Write + Seek, frame: &Frame) -> std::io::Result<()> {
    let texels = (frame.width * frame.height) as usize;
    let plane = |v: &[half::f16], c: usize| FlatSamples::F16((0..texels).map(|i| v[i * 4 + c]).collect());
    let mut channels: Vec<AnyChannel<FlatSamples>> =
        ["R", "G", "B", "A"].iter().enumerate().map(|(c, name)| AnyChannel::new(*name, plane(&frame.rgba, c))).collect();
    if let Some(n) = &frame.aovs.normal {
        channels.extend(["N.X", "N.Y", "N.Z"].iter().enumerate().map(|(c, name)| AnyChannel::new(*name, plane(n, c))));
    }
    if let Some(z) = &frame.aovs.depth {
        channels.push(AnyChannel::new("Z", FlatSamples::F32(z.clone())));
    }
    // Scan lines and ZIP: small goldens, and fast enough not to hold the turntable back.
    let encoding = Encoding { compression: Compression::ZIP16, blocks: Blocks::ScanLines, line_order: LineOrder::Increasing };
    let size = (frame.width as usize, frame.height as usize);
    let layer = Layer::new(size, LayerAttributes::default(), encoding, AnyChannels::sort(SmallVec::from_vec(channels)));
    Image::from_layer(layer).write().non_parallel().to_buffered(w).map_err(|e| match e {
        exr::error::Error::Io(io) => io,
        other => std::io::Error::other(other.to_string()),
    })
}
