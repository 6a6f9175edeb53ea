//! `lacquer preview DIR`: review outputs. A labelled contact sheet (PNG) and a turntable
//! movie (MP4, H.264 through ffmpeg; an animated PNG where ffmpeg is missing) of a folder
//! of frames, or for a batch's folder of such folders one contact-sheet cell per asset
//! and one movie per asset. Scene-linear frames reach the display through a stated view
//! transform: `srgb` (clamped to [0, 1], the sRGB curve) or `filmic` (Narkowicz's fit of
//! the ACES filmic tone curve, then the sRGB curve).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::error::{output_error, CliError};
use lacquer_importer::srgb_encode;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum View {
    /// Clamp to [0, 1], then the sRGB transfer curve.
    Srgb,
    /// Narkowicz's fit of the ACES filmic curve (highlights roll off), then sRGB.
    Filmic,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Movie {
    /// MP4 where ffmpeg is installed, else an animated PNG.
    Auto,
    /// MP4, H.264 (yuv420p) through ffmpeg.
    Mp4,
    /// Animated PNG, written here (no ffmpeg).
    Apng,
    /// No movie.
    None,
}

#[derive(clap::Args, Debug)]
pub struct PreviewArgs {
    /// A folder of frame_NNNN.exr (one turntable), or a folder of such folders (a batch).
    pub dir: PathBuf,
    /// Where the contact sheet and movies go (default: DIR/preview).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The view transform from scene-linear to the display.
    #[arg(long, value_enum, default_value_t = View::Srgb)]
    pub view: View,
    /// Exposure in stops, applied before the view transform.
    #[arg(long, value_name = "EV", default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    /// Frames per second of the movie.
    #[arg(long, default_value_t = 24)]
    pub fps: u32,
    /// Largest width of a contact-sheet cell (frames are scaled down to it, never up).
    #[arg(long, default_value_t = 256)]
    pub thumb: u32,
    #[arg(long, value_enum, default_value_t = Movie::Auto)]
    pub movie: Movie,
}

/// An 8-bit RGB picture.
struct Picture {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

/// A scene-linear RGB frame.
struct Linear {
    width: usize,
    height: usize,
    rgb: Vec<[f32; 3]>,
}

fn read_linear(path: &Path) -> Result<Linear, CliError> {
    let (width, height, rgb) =
        crate::golden::images::read_rgb(path).map_err(|e| CliError::Input(format!("not a readable RGB EXR: {e}")))?;
    Ok(Linear { width, height, rgb })
}

/// Steps of the sRGB curve's table: finer than an 8-bit step everywhere (the curve's
/// steepest slope, 12.92, makes one table step 0.8 of an 8-bit step).
const SRGB_STEPS: usize = 4096;

/// The sRGB curve over [0, 1] in `SRGB_STEPS` steps, built once.
fn srgb_table() -> &'static [u8; SRGB_STEPS + 1] {
    static TABLE: std::sync::OnceLock<[u8; SRGB_STEPS + 1]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|i| srgb_encode(i as f32 / SRGB_STEPS as f32)))
}

/// Display value of one scene-linear channel: the view's curve to [0, 1], then sRGB.
fn display(v: f32, view: View, gain: f32) -> u8 {
    let v = v * gain;
    let t = match view {
        View::Srgb => v,
        View::Filmic => {
            let v = v.max(0.0);
            (v * (2.51 * v + 0.03)) / (v * (2.43 * v + 0.59) + 0.14)
        }
    };
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    srgb_table()[(t * SRGB_STEPS as f32 + 0.5) as usize]
}

/// `frame` scaled down to `width` (area average, in linear light) and through the view.
fn to_picture(frame: &Linear, width: usize, view: View, gain: f32) -> Picture {
    let width = width.clamp(1, frame.width);
    let height = ((frame.height * width) as f64 / frame.width as f64).round().max(1.0) as usize;
    let mut rgb = Vec::with_capacity(width * height * 3);
    for y in 0..height {
        let (y0, y1) = (y * frame.height / height, ((y + 1) * frame.height / height).max(y * frame.height / height + 1));
        for x in 0..width {
            let (x0, x1) = (x * frame.width / width, ((x + 1) * frame.width / width).max(x * frame.width / width + 1));
            let mut acc = [0f32; 3];
            for sy in y0..y1 {
                for p in &frame.rgb[sy * frame.width + x0..sy * frame.width + x1] {
                    for c in 0..3 {
                        acc[c] += if p[c].is_finite() { p[c] } else { 0.0 };
                    }
                }
            }
            let n = ((y1 - y0) * (x1 - x0)) as f32;
            rgb.extend(acc.map(|a| display(a / n, view, gain)));
        }
    }
    Picture { width, height, rgb }
}

/// The frames of one turntable folder, in frame order.
fn frames_in(dir: &Path) -> Vec<PathBuf> {
    let mut frames: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            name.starts_with("frame_") && name.ends_with(".exr") && p.is_file()
        })
        .collect();
    frames.sort();
    frames
}

const LABEL_SCALE: usize = 2;
const LABEL_HEIGHT: usize = 8 * LABEL_SCALE + 6;
const GAP: usize = 4;
const BACKGROUND: u8 = 40;

/// Draws `text` (ASCII; the 8x8 public-domain font, doubled) at (x, y) in `colour`,
/// clipped to `max_width` pixels.
fn draw_text(pic: &mut Picture, x: usize, y: usize, text: &str, max_width: usize, colour: u8) {
    for (i, ch) in text.chars().enumerate() {
        let gx = x + i * 8 * LABEL_SCALE;
        if gx + 8 * LABEL_SCALE > x + max_width {
            break;
        }
        let glyph = font8x8::legacy::BASIC_LEGACY[if ch.is_ascii() { ch as usize } else { '?' as usize }];
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) == 0 {
                    continue;
                }
                for dy in 0..LABEL_SCALE {
                    for dx in 0..LABEL_SCALE {
                        let (px, py) = (gx + col * LABEL_SCALE + dx, y + row * LABEL_SCALE + dy);
                        if px < pic.width && py < pic.height {
                            let at = (py * pic.width + px) * 3;
                            pic.rgb[at..at + 3].fill(colour);
                        }
                    }
                }
            }
        }
    }
}

/// Cells in a grid, each with its label underneath, under a title line (clipped).
fn contact_sheet(cells: &[(String, Picture)], title: &str) -> Picture {
    let cols = (cells.len() as f64).sqrt().ceil().max(1.0) as usize;
    let rows = cells.len().div_ceil(cols);
    let cell_w = cells.iter().map(|(_, p)| p.width).max().unwrap_or(1);
    let cell_h = cells.iter().map(|(_, p)| p.height).max().unwrap_or(1) + LABEL_HEIGHT;
    let width = GAP + cols * (cell_w + GAP);
    let height = LABEL_HEIGHT + GAP + rows * (cell_h + GAP);
    let mut sheet = Picture { width, height, rgb: vec![BACKGROUND; width * height * 3] };
    draw_text(&mut sheet, GAP, 3, title, width - GAP, 255);
    for (i, (label, pic)) in cells.iter().enumerate() {
        let (x0, y0) = (GAP + (i % cols) * (cell_w + GAP), LABEL_HEIGHT + GAP + (i / cols) * (cell_h + GAP));
        for y in 0..pic.height {
            let src = &pic.rgb[y * pic.width * 3..(y + 1) * pic.width * 3];
            let at = ((y0 + y) * width + x0) * 3;
            sheet.rgb[at..at + src.len()].copy_from_slice(src);
        }
        draw_text(&mut sheet, x0, y0 + pic.height + 3, label, cell_w, 220);
    }
    sheet
}

/// Writes `bytes` through a temporary file renamed into place.
fn write_png(path: &Path, pic: &Picture) -> Result<(), CliError> {
    let img = image::RgbImage::from_raw(pic.width as u32, pic.height as u32, pic.rgb.clone())
        .ok_or_else(|| CliError::Output(format!("{}: picture of the wrong size", path.display())))?;
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png).map_err(|e| output_error(path, e))?;
    crate::output::write_atomic(path, &bytes)
}

/// An animated PNG of `frames` (all of one size) at `fps`.
fn write_apng(path: &Path, frames: &[Picture], fps: u32) -> Result<(), CliError> {
    let (w, h) = (frames[0].width as u32, frames[0].height as u32);
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let err = |e: png::EncodingError| output_error(path, e);
        enc.set_animated(frames.len() as u32, 0).map_err(err)?;
        enc.set_frame_delay(1, fps.clamp(1, u16::MAX as u32) as u16).map_err(err)?;
        let mut writer = enc.write_header().map_err(err)?;
        for f in frames {
            writer.write_image_data(&f.rgb).map_err(err)?;
        }
        writer.finish().map_err(err)?;
    }
    crate::output::write_atomic(path, &bytes)
}

/// ffmpeg, where it is installed.
fn ffmpeg() -> Option<PathBuf> {
    let found = Command::new("ffmpeg").arg("-version").stdout(Stdio::null()).stderr(Stdio::null()).status();
    found.ok().filter(|s| s.success()).map(|_| PathBuf::from("ffmpeg"))
}

/// An H.264 MP4 of `frames` at `fps` through ffmpeg, raw RGB on its stdin.
fn write_mp4(ffmpeg: &Path, path: &Path, frames: &[Picture], fps: u32) -> Result<(), CliError> {
    let tmp = crate::output::sibling(path, "tmp");
    // Created (empty) and registered here, so that an interrupt removes it; ffmpeg's -y
    // writes over it.
    let (_, in_flight) =
        lacquer_schema::inflight::create(&tmp, |p| std::fs::File::create(p)).map_err(|e| output_error(&tmp, e))?;
    let (w, h) = (frames[0].width, frames[0].height);
    let mut child = Command::new(ffmpeg)
        .args(["-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24"])
        .args(["-s", &format!("{w}x{h}"), "-framerate", &fps.to_string(), "-i", "-"])
        // yuv420p (what players take) needs even sizes.
        .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-preset", "veryfast", "-crf", "18"])
        .args(["-pix_fmt", "yuv420p", "-movflags", "+faststart", "-f", "mp4"])
        .arg(&tmp)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            CliError::Tool(format!("cannot run ffmpeg: {e}"))
        })?;
    let fed = {
        let mut stdin = child.stdin.take().expect("stdin is piped");
        frames.iter().try_for_each(|f| stdin.write_all(&f.rgb))
    };
    let out = child.wait_with_output().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        CliError::Tool(format!("ffmpeg: {e}"))
    })?;
    if !out.status.success() || fed.is_err() {
        let _ = std::fs::remove_file(&tmp);
        return Err(CliError::Tool(format!(
            "ffmpeg failed writing {} ({}): {}",
            path.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    let renamed = std::fs::rename(&tmp, path).map_err(|e| output_error(path, e));
    drop(in_flight);
    renamed
}

/// One turntable's movie in `out` (`<stem>.mp4` or `<stem>.png`); returns its path.
/// `read` holds frames already read (by index), which are not read again.
fn write_movie(
    args: &PreviewArgs,
    out: &Path,
    stem: &str,
    frames: &[PathBuf],
    mut read: Vec<Option<Linear>>,
    ffmpeg: Option<&Path>,
) -> Result<Option<PathBuf>, CliError> {
    let gain = args.exposure.exp2();
    let kind = match (args.movie, ffmpeg) {
        (Movie::None, _) => return Ok(None),
        (Movie::Auto, Some(_)) | (Movie::Mp4, _) => Movie::Mp4,
        (Movie::Auto, None) | (Movie::Apng, _) => Movie::Apng,
    };
    let mut pictures = Vec::with_capacity(frames.len());
    for (i, f) in frames.iter().enumerate() {
        let linear = match read.get_mut(i).and_then(Option::take) {
            Some(l) => l,
            None => read_linear(f)?,
        };
        if let Some(first) = pictures.first() {
            let first: &Picture = first;
            if (first.width, first.height) != (linear.width, linear.height) {
                return Err(CliError::Input(format!(
                    "{}: {}x{}, the turntable's first frame is {}x{}",
                    f.display(),
                    linear.width,
                    linear.height,
                    first.width,
                    first.height
                )));
            }
        }
        pictures.push(to_picture(&linear, linear.width, args.view, gain));
    }
    let path = if kind == Movie::Mp4 {
        let ffmpeg = ffmpeg.ok_or_else(|| CliError::Tool("--movie mp4 needs ffmpeg: `apt-get install ffmpeg`".into()))?;
        let path = out.join(format!("{stem}.mp4"));
        write_mp4(ffmpeg, &path, &pictures, args.fps)?;
        path
    } else {
        let path = out.join(format!("{stem}.png"));
        write_apng(&path, &pictures, args.fps)?;
        path
    };
    Ok(Some(path))
}

pub fn run(args: &PreviewArgs) -> Result<(), CliError> {
    let dir = &args.dir;
    if !dir.is_dir() {
        return Err(CliError::Input(format!("{}: not a folder of frames", dir.display())));
    }
    if args.fps == 0 || args.thumb == 0 {
        return Err(CliError::Usage("--fps and --thumb must be at least 1".into()));
    }
    let out = args.out.clone().unwrap_or_else(|| dir.join("preview"));
    let gain = args.exposure.exp2();
    let view = match args.view {
        View::Srgb => "sRGB",
        View::Filmic => "filmic (ACES fit)",
    };
    let ffmpeg = if args.movie == Movie::Auto || args.movie == Movie::Mp4 { ffmpeg() } else { None };
    let frames = frames_in(dir);
    // One turntable, or a batch: every sub-folder that holds frames, by name.
    let turntables: Vec<(String, Vec<PathBuf>)> = if !frames.is_empty() {
        let name =
            dir.canonicalize().ok().and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned())).unwrap_or_default();
        vec![(name, frames)]
    } else {
        let mut subs: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| CliError::Input(format!("{}: {e}", dir.display())))?
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.is_dir())
            .collect();
        subs.sort();
        subs.into_iter()
            .filter(|p| p != &out)
            .map(|p| (p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(), frames_in(&p)))
            .filter(|(_, f)| !f.is_empty())
            .collect()
    };
    if turntables.is_empty() {
        return Err(CliError::Input(format!("{}: no frame_NNNN.exr in it or in its folders", dir.display())));
    }
    std::fs::create_dir_all(&out).map_err(|e| output_error(&out, e))?;
    let batch = turntables.len() > 1 || frames_in(dir).is_empty();
    // The sheet: every frame of one turntable, or each asset's first frame.
    let mut cells = Vec::new();
    // A single turntable's frames, kept for its movie.
    let mut kept: Vec<Option<Linear>> = Vec::new();
    for (name, frames) in &turntables {
        let shown: &[PathBuf] = if batch { &frames[..1] } else { frames };
        for f in shown {
            let linear = read_linear(f)?;
            let label = if batch {
                name.clone()
            } else {
                f.file_stem().map(|s| s.to_string_lossy().replace("frame_", "frame ")).unwrap_or_default()
            };
            cells.push((label, to_picture(&linear, args.thumb as usize, args.view, gain)));
            // Kept for the movie unless that is much memory (32 Mpixel in all, 384 MB).
            if !batch && linear.width * linear.height * frames.len() <= 1 << 25 {
                kept.push(Some(linear));
            }
        }
    }
    let title = format!("{}  view: {view}  exposure {:+}", dir.display(), args.exposure);
    let sheet_path = out.join("contact_sheet.png");
    write_png(&sheet_path, &contact_sheet(&cells, &title))?;
    eprintln!("{}: {} cells, view {view}", sheet_path.display(), cells.len());
    for (name, frames) in &turntables {
        let stem = if batch { name.as_str() } else { "turntable" };
        if let Some(movie) = write_movie(args, &out, stem, frames, std::mem::take(&mut kept), ffmpeg.as_deref())? {
            eprintln!("{}: {} frames at {} fps", movie.display(), frames.len(), args.fps);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_transforms() {
        assert_eq!(display(1.0, View::Srgb, 1.0), 255);
        assert_eq!(display(4.0, View::Srgb, 1.0), 255);
        assert_eq!(display(0.5, View::Srgb, 0.5), srgb_encode(0.25));
        // The filmic curve rolls highlights off: 1.0 is below white, 16 near it.
        assert!(display(1.0, View::Filmic, 1.0) < 255 && display(16.0, View::Filmic, 1.0) >= 250);
        assert_eq!(display(f32::NAN, View::Filmic, 1.0), 0);
    }

    #[test]
    fn downscaling_averages_in_linear_light() {
        let frame = Linear { width: 2, height: 2, rgb: vec![[1.0; 3], [0.0; 3], [0.0; 3], [1.0; 3]] };
        let p = to_picture(&frame, 1, View::Srgb, 1.0);
        assert_eq!((p.width, p.height), (1, 1));
        assert_eq!(p.rgb, vec![srgb_encode(0.5); 3]);
    }
}
