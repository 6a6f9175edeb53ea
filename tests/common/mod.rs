//! Helpers the batch and farm tests share: the binary, its output, EXR pixels.
#![allow(dead_code)]

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn lacquer() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_lacquer"));
    c.current_dir(root());
    c
}

pub fn text(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn json_stdout(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {}", text(o)))
}

/// Names in a folder, sorted; empty when it does not exist.
pub fn entries(dir: &Path) -> BTreeSet<String> {
    match std::fs::read_dir(dir) {
        Ok(rd) => rd.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => BTreeSet::new(),
        Err(e) => panic!("{}: {e}", dir.display()),
    }
}

pub fn frame_name(n: u32) -> String {
    format!("frame_{n:04}.exr")
}

/// An EXR's first layer: its size, and every channel as (name, samples as bits).
pub type Channels = ((usize, usize), Vec<(String, Vec<u32>)>);

pub fn exr_channels(path: &Path) -> Channels {
    use exr::prelude::*;
    let image = read_all_flat_layers_from_file(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let layer = &image.layer_data[0];
    let channels = layer
        .channel_data
        .list
        .iter()
        .map(|c| {
            let bits = match &c.sample_data {
                FlatSamples::F16(v) => v.iter().map(|s| s.to_bits() as u32).collect(),
                FlatSamples::F32(v) => v.iter().map(|s| s.to_bits()).collect(),
                FlatSamples::U32(v) => v.clone(),
            };
            (c.name.to_string(), bits)
        })
        .collect();
    ((layer.size.width(), layer.size.height()), channels)
}

/// Asserts that two folders hold the same frames, pixel for pixel.
pub fn assert_same_frames(a: &Path, b: &Path, frames: impl IntoIterator<Item = u32>) {
    for n in frames {
        let (pa, pb) = (a.join(frame_name(n)), b.join(frame_name(n)));
        assert!(exr_channels(&pa) == exr_channels(&pb), "{} and {} differ", pa.display(), pb.display());
    }
}
