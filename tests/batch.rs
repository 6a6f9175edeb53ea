//! Batch rendering end to end on the real device: several assets in one process, a
//! manifest with overrides, a failing asset among good ones, exposure, resuming after a
//! SIGKILL, and the preview's contact sheet and movie (decoded with ffprobe).

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::*;

#[test]
fn a_batch_renders_every_asset_and_reports_the_one_that_fails() {
    let dir = tempfile::tempdir().unwrap();
    let broken = dir.path().join("broken.glb");
    std::fs::write(&broken, "not a glb").unwrap();
    let template = format!("{}/{{stem}}", dir.path().join("out").display());
    let o = lacquer()
        .args(["render", "samples/ext_sheen.glb"])
        .arg(&broken)
        .args(["samples/textured_normal.glb", "--turntable", "3", "--size", "24x16", "--json", "--out", &template])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let s = json_stdout(&o);
    assert_eq!(
        (s["rendered"].as_u64(), s["failed"].as_u64(), s["frames_rendered"].as_u64()),
        (Some(2), Some(1), Some(6)),
        "{s:#}"
    );
    let by_name = |n: &str| {
        s["assets"].as_array().unwrap().iter().find(|a| a["name"] == n).unwrap_or_else(|| panic!("{n}: {s:#}")).clone()
    };
    let failed = by_name("broken");
    assert_eq!(failed["status"], "failed");
    assert_eq!(failed["exit_code"], 3);
    assert!(failed["error"].as_str().unwrap().contains("broken.glb"), "{failed:#}");
    for name in ["ext_sheen", "textured_normal"] {
        let a = by_name(name);
        assert_eq!(
            (a["status"].as_str(), a["rendered"].as_u64(), a["frames_rendered"].as_str()),
            (Some("rendered"), Some(3), Some("0-2"))
        );
        let frames = entries(&dir.path().join("out").join(name));
        assert_eq!(frames, (0..3).map(frame_name).collect(), "{name}");
        assert_eq!(exr_channels(&dir.path().join("out").join(name).join(frame_name(1))).0, (24, 16));
    }
    assert!(!dir.path().join("out/broken").exists());
    let log = stderr(&o);
    assert!(log.contains("broken: FAILED") && log.contains("3 assets: 2 rendered, 0 up to date, 1 failed"), "{log}");

    // Several assets into one folder is refused before anything renders.
    let one = dir.path().join("one").display().to_string();
    let o =
        lacquer().args(["render", "samples/ext_sheen.glb", "samples/textured_normal.glb", "--out", &one]).output().unwrap();
    assert_eq!(o.status.code(), Some(64), "{}", text(&o));
    assert!(stderr(&o).contains("{stem}"), "{}", text(&o));
}

#[test]
fn a_manifest_overrides_settings_per_asset_and_a_bad_one_renders_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let root = root();
    let manifest = dir.path().join("turntables.toml");
    std::fs::write(
        &manifest,
        format!(
            r#"out = "renders/{{name}}"
[defaults]
turntable = 4
size = "32x32"
frames = "1-2"

[[asset]]
path = "{root}/samples/ext_emissive_strength.glb"
name = "emissive"

[[asset]]
path = "{root}/samples/metal_rough_grid.glb"
size = "16x8"
frames = 3
exposure = -1
"#,
            root = root.display()
        ),
    )
    .unwrap();
    let o = lacquer().arg("render").arg("--manifest").arg(&manifest).arg("--json").output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let renders = dir.path().join("renders");
    assert_eq!(entries(&renders.join("emissive")), [1, 2].map(frame_name).into());
    assert_eq!(entries(&renders.join("metal_rough_grid")), [frame_name(3)].into());
    assert_eq!(exr_channels(&renders.join("emissive").join(frame_name(2))).0, (32, 32));
    assert_eq!(exr_channels(&renders.join("metal_rough_grid").join(frame_name(3))).0, (16, 8));

    // A missing asset: the manifest's line, exit 3, nothing rendered at all.
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        format!(
            "out = \"bad/{{name}}\"\n[[asset]]\npath = \"{}/samples/ext_sheen.glb\"\n\n[[asset]]\npath = \"nowhere.glb\"\n",
            root.display()
        ),
    )
    .unwrap();
    let o = lacquer().arg("render").arg("--manifest").arg(&bad).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(stderr(&o).contains(&format!("{}:6: asset `nowhere.glb`: no such file", bad.display())), "{}", text(&o));
    assert!(!dir.path().join("bad").exists(), "something was rendered");
    // One that does not parse.
    std::fs::write(&bad, "out = \"bad/{name}\"\n[[asset]]\npath = 3\n").unwrap();
    let o = lacquer().arg("render").arg("--manifest").arg(&bad).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(stderr(&o).contains(&format!("{}:3: ", bad.display())), "{}", text(&o));
}

fn rgba(path: &Path) -> Vec<[f32; 4]> {
    let (_, channels) = exr_channels(path);
    let plane = |name: &str| channels.iter().find(|(n, _)| n == name).unwrap().1.clone();
    let (r, g, b, a) = (plane("R"), plane("G"), plane("B"), plane("A"));
    let f = |bits: u32| half::f16::from_bits(bits as u16).to_f32();
    (0..r.len()).map(|i| [f(r[i]), f(g[i]), f(b[i]), f(a[i])]).collect()
}

#[test]
fn exposure_scales_the_linear_colour_once() {
    let dir = tempfile::tempdir().unwrap();
    let render = |out: &Path, extra: &[&str]| {
        let o = lacquer()
            .args(["render", "--turntable", "2", "--frames", "0", "--size", "24x24", "--json", "--out"])
            .arg(out)
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        json_stdout(&o)
    };
    let (plain, up) = (dir.path().join("plain"), dir.path().join("up"));
    render(&plain, &[]);
    render(&up, &["--exposure", "1"]);
    let (a, b) = (rgba(&plain.join(frame_name(0))), rgba(&up.join(frame_name(0))));
    // Doubling is exact in half float (no value here is near its overflow).
    assert!(a.iter().any(|p| p[0] > 0.05));
    for (p, q) in a.iter().zip(&b) {
        assert_eq!([p[0] * 2.0, p[1] * 2.0, p[2] * 2.0, p[3]], *q);
    }
    // Rendering again with the same exposure finds the frame complete: not scaled twice.
    let again = render(&up, &["--exposure", "1"]);
    assert_eq!(again["assets"][0]["up_to_date"], 1, "{again:#}");
    assert_eq!(rgba(&up.join(frame_name(0))), b);
    // Another exposure is another render: the frame is redone, from the linear output.
    let down = render(&up, &["--exposure", "-2"]);
    assert_eq!(down["assets"][0]["rendered"], 1, "{down:#}");
    for (p, q) in a.iter().zip(rgba(&up.join(frame_name(0)))) {
        assert_eq!([p[0] * 0.25, p[1] * 0.25, p[2] * 0.25, p[3]], q);
    }
}

/// (inode, modification time) of every frame in `dir`.
fn stamps(dir: &Path) -> Vec<(String, u64, std::time::SystemTime)> {
    entries(dir)
        .into_iter()
        .filter(|n| n.ends_with(".exr"))
        .map(|n| {
            let m = std::fs::metadata(dir.join(&n)).unwrap();
            (n, inode(&m), m.modified().unwrap())
        })
        .collect()
}

/// A rewritten frame is a new file (written beside, renamed over): a new inode on unix.
#[cfg(unix)]
fn inode(m: &std::fs::Metadata) -> u64 {
    std::os::unix::fs::MetadataExt::ino(m)
}

/// Elsewhere only the modification time tells.
#[cfg(not(unix))]
fn inode(_: &std::fs::Metadata) -> u64 {
    0
}

#[test]
fn a_run_killed_mid_way_resumes_with_only_the_missing_frames_and_matches_an_uninterrupted_one() {
    const FRAMES: u32 = 40;
    let dir = tempfile::tempdir().unwrap();
    let (killed, whole) = (dir.path().join("killed"), dir.path().join("whole"));
    let args = ["render", "--turntable", "40", "--size", "96x96", "--json", "--out"];
    let mut child = lacquer()
        .args(args)
        .arg(&killed)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while entries(&killed).iter().filter(|n| n.ends_with(".exr")).count() < 3 {
        assert!(child.try_wait().unwrap().is_none(), "the render ended before it could be killed");
        assert!(start.elapsed() < Duration::from_secs(120), "no frames after 120 s");
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let before = stamps(&killed);
    assert!(before.len() >= 3 && (before.len() as u32) < FRAMES, "{} frames before the kill", before.len());
    // A frame cut short under its final name (as by a full disk elsewhere) is not complete.
    let cut = killed.join(&before[0].0);
    let bytes = std::fs::read(&cut).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();

    let o = lacquer().args(args).arg(&killed).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let s = json_stdout(&o);
    let asset = &s["assets"][0];
    let kept = before.len() - 1;
    assert_eq!(asset["rendered"].as_u64(), Some(FRAMES as u64 - kept as u64), "{s:#}");
    assert_eq!(asset["up_to_date"].as_u64(), Some(kept as u64), "{s:#}");
    let after = stamps(&killed);
    assert_eq!(after.len(), FRAMES as usize);
    for b in &before[1..] {
        assert!(after.contains(b), "{} was rendered again", b.0);
    }
    assert!(!after.contains(&before[0]), "the cut frame was kept");
    assert!(entries(&killed).iter().all(|n| !n.ends_with(".tmp")), "temporary files left: {:?}", entries(&killed));

    let o = lacquer().args(args).arg(&whole).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_same_frames(&killed, &whole, 0..FRAMES);

    // --force renders every frame again.
    let o = lacquer()
        .args(["render", "--turntable", "40", "--frames", "0-1", "--size", "96x96", "--json", "--force", "--out"])
        .arg(&killed)
        .output()
        .unwrap();
    assert_eq!(json_stdout(&o)["assets"][0]["rendered"], 2, "{}", text(&o));
}

/// ffprobe's view of a movie: (frames, width, height).
fn probe(movie: &Path) -> (u64, u64, u64) {
    let o = std::process::Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-count_frames",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=nb_read_frames,width,height,codec_name",
            "-of",
            "json",
        ])
        .arg(movie)
        .output()
        .expect("ffprobe runs (scripts/setup installs ffmpeg)");
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let s = &v["streams"][0];
    assert_eq!(s["codec_name"], "h264", "{v:#}");
    let n = s["nb_read_frames"].as_str().and_then(|n| n.parse().ok()).unwrap();
    (n, s["width"].as_u64().unwrap(), s["height"].as_u64().unwrap())
}

#[test]
fn preview_writes_a_contact_sheet_and_a_movie_that_decode() {
    let dir = tempfile::tempdir().unwrap();
    let batch = dir.path().join("batch");
    let template = format!("{}/{{stem}}", batch.display());
    let o = lacquer()
        .args([
            "render",
            "samples/ext_sheen.glb",
            "samples/ext_iridescence.glb",
            "--turntable",
            "5",
            "--size",
            "48x32",
            "--out",
            &template,
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));

    // One turntable: every frame on the sheet, an H.264 movie of every frame.
    let one = batch.join("ext_sheen");
    let o = lacquer().arg("preview").arg(&one).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let sheet = image::open(one.join("preview/contact_sheet.png")).unwrap().to_rgb8();
    // 5 cells in 3 columns, 2 rows of 48x32 cells with their labels.
    assert_eq!(sheet.dimensions(), (4 + 3 * (48 + 4), 22 + 4 + 2 * (32 + 22 + 4)));
    assert_eq!(probe(&one.join("preview/turntable.mp4")), (5, 48, 32));

    // A batch: one cell per asset, one movie each; --movie apng needs no ffmpeg.
    let out = dir.path().join("review");
    let o = lacquer()
        .arg("preview")
        .arg(&batch)
        .arg("--out")
        .arg(&out)
        .args(["--view", "filmic", "--movie", "apng"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let sheet = image::open(out.join("contact_sheet.png")).unwrap().to_rgb8();
    assert_eq!(sheet.dimensions(), (4 + 2 * (48 + 4), 22 + 4 + (32 + 22 + 4)));
    for name in ["ext_sheen", "ext_iridescence"] {
        let decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(out.join(format!("{name}.png"))).unwrap()));
        let reader = decoder.read_info().unwrap();
        let info = reader.info();
        assert_eq!((info.width, info.height), (48, 32));
        assert_eq!(info.animation_control.map(|a| a.num_frames), Some(5), "{name}");
    }

    // No frames: bad input.
    let o = lacquer().arg("preview").arg(dir.path().join("batch/ext_sheen/preview")).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
}

/// A manifest's per-asset view keys are the render flags: `ortho` and `elevation` in an
/// `[[asset]]` render the pixels `render --ortho` / `--elevation` render, and not the orbit's.
#[test]
fn a_manifests_view_keys_render_as_the_flags_do() {
    let dir = tempfile::tempdir().unwrap();
    let asset = root().join("samples/ext_sheen.glb");
    let manifest = dir.path().join("views.toml");
    std::fs::write(
        &manifest,
        format!(
            "out = \"m/{{name}}\"\n[defaults]\nturntable = 1\nsize = \"24x24\"\nframes = \"0\"\n\n\
             [[asset]]\npath = \"{a}\"\nname = \"side\"\northo = \"+X\"\n\n\
             [[asset]]\npath = \"{a}\"\nname = \"high\"\nelevation = 60\n\n\
             [[asset]]\npath = \"{a}\"\nname = \"orbit\"\n",
            a = asset.display()
        ),
    )
    .unwrap();
    let o = lacquer().arg("render").arg("--manifest").arg(&manifest).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let flags = |name: &str, extra: &[&str]| {
        let out = dir.path().join("f").join(name);
        let o = lacquer()
            .arg("render")
            .arg(&asset)
            .args(["--turntable", "1", "--size", "24x24", "--frames", "0", "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        rgba(&out.join(frame_name(0)))
    };
    let frame = |name: &str| rgba(&dir.path().join("m").join(name).join(frame_name(0)));
    let orbit = frame("orbit");
    assert_eq!(orbit, flags("orbit", &[]));
    for (name, extra) in [("side", ["--ortho", "+X"]), ("high", ["--elevation", "60"])] {
        let f = frame(name);
        assert_eq!(f, flags(name, &extra), "{name}: the manifest's key and the flag");
        assert_ne!(f, orbit, "{name}: not the orbit's frame");
    }
}

/// A manifest's `camera` key renders through the asset's own camera, as `render --camera`
/// does: a triangle with two cameras, one on its axis and one beside it.
#[test]
fn a_manifests_camera_key_renders_as_the_flag_does() {
    let dir = tempfile::tempdir().unwrap();
    let asset = write_two_camera_triangle(dir.path());
    let manifest = dir.path().join("cams.toml");
    std::fs::write(
        &manifest,
        format!(
            "out = \"m/{{name}}\"\n[defaults]\nturntable = 1\nsize = \"16x16\"\n\n\
             [[asset]]\npath = \"{a}\"\nname = \"ahead\"\ncamera = \"ahead\"\n\n\
             [[asset]]\npath = \"{a}\"\nname = \"aside\"\ncamera = \"aside\"\n\n\
             [[asset]]\npath = \"{a}\"\nname = \"orbit\"\n",
            a = asset.display()
        ),
    )
    .unwrap();
    let o = lacquer().arg("render").arg("--manifest").arg(&manifest).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let frame = |name: &str| rgba(&dir.path().join("m").join(name).join(frame_name(0)));
    let flags = |name: &str| {
        let out = dir.path().join("f").join(name);
        let o = lacquer()
            .arg("render")
            .arg(&asset)
            .args(["--turntable", "1", "--size", "16x16", "--camera", name, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        rgba(&out.join(frame_name(0)))
    };
    let orbit = frame("orbit");
    for name in ["ahead", "aside"] {
        let f = frame(name);
        assert_eq!(f, flags(name), "{name}: the manifest's camera key and --camera");
        assert_ne!(f, orbit, "{name}: not the orbit's frame");
    }
    assert_ne!(frame("ahead"), frame("aside"), "the two cameras see different pictures");
    // A camera the asset lacks fails that asset (exit 1 for the batch), naming the cameras it has.
    std::fs::write(
        &manifest,
        format!(
            "out = \"n/{{name}}\"\n[[asset]]\npath = \"{}\"\ncamera = \"front\"\nsize = \"16x16\"\nturntable = 1\n",
            asset.display()
        ),
    )
    .unwrap();
    let o = lacquer().arg("render").arg("--manifest").arg(&manifest).output().unwrap();
    assert_ne!(o.status.code(), Some(0), "{}", text(&o));
    assert!(stderr(&o).contains("no camera \"front\""), "{}", text(&o));
}
