//! End-to-end tests of the `lacquer` command line: render (on the real device, tiny
//! frames), bad inputs and their exit codes, usage errors, inspect against the JSON
//! Schema, compile, and `lacquer schema`. Every output goes to a temporary folder.

mod common;
use common::{lacquer, root, text, triangle_bin, triangle_gltf, write_triangle, write_two_camera_triangle, POSITIONS};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

use serde_json::{json, Value};

fn run<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    lacquer().args(args).output().expect("the lacquer binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Every entry of a folder (names), sorted; empty when the folder does not exist.
fn entries(dir: &Path) -> BTreeSet<String> {
    match std::fs::read_dir(dir) {
        Ok(rd) => rd.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => BTreeSet::new(),
        Err(e) => panic!("{}: {e}", dir.display()),
    }
}

// ---------------------------------------------------------------------------------------
// EXR frames
// ---------------------------------------------------------------------------------------

struct Frame {
    width: usize,
    height: usize,
    rgba: Vec<[f32; 4]>,
}

fn read_exr(path: &Path) -> Frame {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let image =
        lacquer_importer::decode_exr(&bytes).unwrap_or_else(|e| panic!("{} is not a readable RGBA EXR: {e}", path.display()));
    Frame { width: image.width as usize, height: image.height as usize, rgba: image.pixels }
}

/// The result of one full `render --turntable 4 --size 64x48` of the built-in sample,
/// shared by the tests that need it (the folder is removed once decoded).
struct FullRun {
    output: Output,
    files: BTreeSet<String>,
    frames: Vec<Frame>,
}

const TURNTABLE: u32 = 4;
const W: usize = 64;
const H: usize = 48;

fn frame_name(n: u32) -> String {
    format!("frame_{n:04}.exr")
}

fn full_run() -> &'static FullRun {
    static FULL: OnceLock<FullRun> = OnceLock::new();
    FULL.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("frames");
        let output = lacquer()
            .args(["render", "--turntable", &TURNTABLE.to_string(), "--size", &format!("{W}x{H}"), "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let files = entries(&out);
        let frames = (0..TURNTABLE).map(|n| out.join(frame_name(n))).filter(|p| p.exists()).map(|p| read_exr(&p)).collect();
        FullRun { output, files, frames }
    })
}

#[test]
fn render_builtin_turntable_writes_exactly_the_frames() {
    let run = full_run();
    assert_eq!(run.output.status.code(), Some(0), "{}", text(&run.output));
    let expected: BTreeSet<String> = (0..TURNTABLE).map(frame_name).collect();
    assert_eq!(run.files, expected, "the output folder holds exactly the frames (no temporary files)");
    assert_eq!(run.frames.len(), TURNTABLE as usize);
    for (n, f) in run.frames.iter().enumerate() {
        assert_eq!((f.width, f.height), (W, H), "frame {n} size");
        assert_eq!(f.rgba.len(), W * H);
        let mut lit = 0;
        for (i, p) in f.rgba.iter().enumerate() {
            for (c, v) in p[..3].iter().enumerate() {
                assert!(v.is_finite() && *v >= 0.0, "frame {n} pixel {i} channel {c} is {v}");
            }
            if p[..3].iter().any(|&v| v > 1e-4) {
                lit += 1;
            }
        }
        assert!(lit > 0, "frame {n} is black");
        // The sample fills part of the frame, against the studio: not one flat colour.
        let first = f.rgba[0];
        assert!(f.rgba.iter().any(|p| p[..3] != first[..3]), "frame {n} is a single colour {first:?}");
    }
    // A turntable: the frames differ from each other.
    assert!(
        run.frames[0].rgba.iter().zip(&run.frames[1].rgba).any(|(a, b)| a != b),
        "frames 0 and 1 are identical: the camera did not orbit"
    );
}

#[test]
fn render_frame_range_matches_the_full_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("part");
    let o = lacquer()
        .args(["render", "--turntable", &TURNTABLE.to_string(), "--size", &format!("{W}x{H}"), "--frames", "1-2"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let expected: BTreeSet<String> = [1, 2].into_iter().map(frame_name).collect();
    assert_eq!(entries(&out), expected);
    let full = full_run();
    assert_eq!(full.output.status.code(), Some(0), "full run: {}", text(&full.output));
    assert_eq!(full.frames.len(), TURNTABLE as usize);
    for n in [1u32, 2] {
        let part = read_exr(&out.join(frame_name(n)));
        let whole = &full.frames[n as usize];
        assert_eq!((part.width, part.height), (whole.width, whole.height), "frame {n}");
        let differing = part
            .rgba
            .iter()
            .zip(&whole.rgba)
            .filter(|(a, b)| a.iter().zip(b.iter()).any(|(x, y)| x.to_bits() != y.to_bits()))
            .count();
        assert_eq!(differing, 0, "frame {n} of --frames 1-2 differs from the full run's in {differing} pixels");
    }
}

// ---------------------------------------------------------------------------------------
// Fixtures: a valid one-triangle glTF (+ .bin), broken in one way each
// ---------------------------------------------------------------------------------------

/// A GLB of the triangle: header, JSON chunk (space-padded), BIN chunk.
fn triangle_glb() -> Vec<u8> {
    let bin = triangle_bin(&POSITIONS);
    let json = serde_json::to_vec(&triangle_gltf(None, bin.len())).unwrap();
    lacquer_importer::glb::write(&json, &bin)
}

fn render_tiny(asset: &Path, out: &Path, extra: &[&str]) -> Output {
    lacquer()
        .arg("render")
        .arg(asset)
        .args(["--turntable", "1", "--size", "16x16", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// Renders `asset` and expects exit 3, the file and `problem` named on stderr, and no
/// frame or temporary file in the output folder.
fn expect_bad_input(asset: &Path, problems: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = render_tiny(asset, &out, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{}: {}", asset.display(), text(&o));
    let file = asset.display().to_string();
    assert!(err.contains(&file), "stderr does not name {file}: {}", text(&o));
    for p in problems {
        assert!(err.contains(p), "stderr does not say `{p}`: {}", text(&o));
    }
    let left = entries(&out);
    assert!(left.is_empty(), "bad input {} left files in --out: {left:?}", asset.display());
}

#[test]
fn the_valid_fixtures_render() {
    // The fixtures below are broken copies of these: they must be valid to begin with.
    let dir = tempfile::tempdir().unwrap();
    let gltf = write_triangle(dir.path(), "ok", &POSITIONS, |_| {});
    let glb = dir.path().join("ok.glb");
    std::fs::write(&glb, triangle_glb()).unwrap();
    for asset in [&gltf, &glb] {
        let out = dir.path().join(format!("out_{}", asset.extension().unwrap().to_string_lossy()));
        let o = render_tiny(asset, &out, &[]);
        assert_eq!(o.status.code(), Some(0), "{}: {}", asset.display(), text(&o));
        assert_eq!(entries(&out), BTreeSet::from([frame_name(0)]), "{}", asset.display());
        let f = read_exr(&out.join(frame_name(0)));
        assert_eq!((f.width, f.height), (16, 16));
        let o = run([OsArg::from("inspect"), asset.into()]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        assert!(String::from_utf8_lossy(&o.stdout).contains("`red plastic`"), "{}", text(&o));
    }
}

type OsArg = std::ffi::OsString;

#[test]
fn missing_file_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    expect_bad_input(&dir.path().join("nowhere.gltf"), &["cannot read"]);
}

#[test]
fn text_file_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("notes.gltf");
    std::fs::write(&p, "these are my notes, not a glTF file\n").unwrap();
    expect_bad_input(&p, &["not a glTF"]);
}

#[test]
fn broken_json_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cut.gltf");
    std::fs::write(&p, r#"{"asset": {"version": "2.0""#).unwrap();
    expect_bad_input(&p, &["invalid glTF JSON"]);
}

#[test]
fn missing_buffer_file_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_triangle(dir.path(), "tri", &POSITIONS, |g| g["buffers"][0]["uri"] = json!("gone.bin"));
    expect_bad_input(&p, &["cannot read buffer", "gone.bin"]);
}

#[test]
fn accessor_out_of_range_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    // 1000 VEC3 floats do not fit the 36-byte view.
    let p = write_triangle(dir.path(), "tri", &POSITIONS, |g| g["accessors"][0]["count"] = json!(1000));
    expect_bad_input(&p, &["accessor 0", "buffer view 0"]);
}

#[test]
fn index_out_of_range_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    // Index 7 names a vertex the triangle does not have.
    let p = write_triangle(dir.path(), "tri", &POSITIONS, |_| {});
    let bin = dir.path().join("tri.bin");
    let mut b = std::fs::read(&bin).unwrap();
    b[62..64].copy_from_slice(&7u16.to_le_bytes());
    std::fs::write(&bin, b).unwrap();
    expect_bad_input(&p, &["index", "is 7", "3 vertices"]);
}

#[test]
fn nan_position_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let mut positions = POSITIONS;
    positions[1][1] = f32::NAN;
    let p = write_triangle(dir.path(), "tri", &positions, |_| {});
    expect_bad_input(&p, &["POSITION", "not finite"]);
}

#[test]
fn glb_with_lying_chunk_length_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let mut glb = triangle_glb();
    // The JSON chunk claims far more bytes than the file holds.
    glb[12..16].copy_from_slice(&100_000u32.to_le_bytes());
    let p = dir.path().join("liar.glb");
    std::fs::write(&p, &glb).unwrap();
    expect_bad_input(&p, &["broken GLB", "chunk 0", "100000"]);

    // The BIN chunk's length runs past the end of the file.
    let mut glb = triangle_glb();
    let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let bin_header = 20 + json_len;
    glb[bin_header..bin_header + 4].copy_from_slice(&4096u32.to_le_bytes());
    let p = dir.path().join("liar_bin.glb");
    std::fs::write(&p, &glb).unwrap();
    expect_bad_input(&p, &["broken GLB", "chunk 1", "4096"]);
}

fn write_png(path: &Path) {
    let img = image::RgbaImage::from_fn(4, 4, |x, y| image::Rgba([(x * 60) as u8, (y * 60) as u8, 128, 255]));
    img.save(path).unwrap();
}

/// asset/tri.gltf whose base colour texture is `../outside.png` (next to asset/).
fn outside_texture_fixture(dir: &Path) -> PathBuf {
    let asset_dir = dir.join("asset");
    std::fs::create_dir(&asset_dir).unwrap();
    write_triangle(&asset_dir, "tri", &POSITIONS, |g| {
        g["images"] = json!([{ "uri": "../outside.png" }]);
        g["textures"] = json!([{ "source": 0 }]);
        g["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": 0 });
    })
}

#[test]
fn texture_outside_the_asset_folder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = outside_texture_fixture(dir.path());
    write_png(&dir.path().join("outside.png"));
    expect_bad_input(&p, &["\"../outside.png\"", "outside the asset's folder"]);
}

/// A symbolic link inside the folder that points out of it: exit 3 from inspect (text and
/// JSON), compile and render, naming the file, the resolved path and the rule; read with
/// `--allow-root` of the target's folder.
#[cfg(unix)]
#[test]
fn a_link_out_of_the_folder_is_refused_by_every_command_unless_its_root_is_allowed() {
    let dir = tempfile::tempdir().unwrap();
    let asset_dir = dir.path().join("asset");
    std::fs::create_dir(&asset_dir).unwrap();
    let elsewhere = dir.path().join("elsewhere");
    std::fs::create_dir(&elsewhere).unwrap();
    write_png(&elsewhere.join("secret.png"));
    std::os::unix::fs::symlink(elsewhere.join("secret.png"), asset_dir.join("link.png")).unwrap();
    let p = write_triangle(&asset_dir, "tri", &POSITIONS, |g| {
        g["images"] = json!([{ "uri": "link.png" }]);
        g["textures"] = json!([{ "source": 0 }]);
        g["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": 0 });
    });
    let real = elsewhere.canonicalize().unwrap().join("secret.png").display().to_string();
    expect_bad_input(&p, &["\"link.png\"", &real, "outside the asset's folder and every allowed root"]);
    let out = dir.path().join("shaders");
    for args in
        [&["inspect"][..], &["inspect", "--json"], &["compile", "--out", out.to_str().unwrap(), "--timing-frames", "0"]]
    {
        let o = lacquer().args(args).arg(&p).output().unwrap();
        assert_eq!(o.status.code(), Some(3), "{args:?}: {}", text(&o));
        assert!(stderr(&o).contains(&real) && stderr(&o).contains(&p.display().to_string()), "{args:?}: {}", text(&o));
    }
    assert!(!out.exists(), "compile wrote {out:?}");
    let o = lacquer().arg("inspect").arg(&p).arg("--allow-root").arg(&elsewhere).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

/// What `validate` flags as unreadable glTF 2.0 is refused by `inspect`, `compile` and
/// `render` too (exit 3, nothing written), the validator's code in the message.
#[test]
fn spec_invalid_structure_is_refused_by_inspect_compile_and_render() {
    let dir = tempfile::tempdir().unwrap();
    type Edit = fn(&mut Value);
    let cases: [(&str, &str, Edit); 3] = [
        ("v3", "UNKNOWN_ASSET_MAJOR_VERSION at /asset/version", |g| g["asset"]["version"] = json!("3.0")),
        ("loop", "NODE_LOOP at /nodes/0", |g| g["nodes"] = json!([{ "mesh": 0, "children": [1] }, { "children": [0] }])),
        ("parents", "NODE_PARENT_OVERRIDE at /nodes/1/children/0", |g| {
            g["nodes"] = json!([{ "children": [2] }, { "children": [2] }, { "mesh": 0 }]);
            g["scenes"] = json!([{ "nodes": [0, 1] }]);
        }),
    ];
    for (name, code, edit) in cases {
        let p = write_triangle(dir.path(), name, &POSITIONS, edit);
        expect_bad_input(&p, &[code]);
        let out = dir.path().join(format!("{name}-shaders"));
        for args in [&["inspect"][..], &["compile", "--out", out.to_str().unwrap(), "--timing-frames", "0"]] {
            let o = lacquer().args(args).arg(&p).output().unwrap();
            assert_eq!(o.status.code(), Some(3), "{args:?}: {}", text(&o));
            assert!(stderr(&o).contains(code) && stderr(&o).contains(&p.display().to_string()), "{args:?}: {}", text(&o));
        }
        assert!(!out.exists(), "compile wrote {out:?}");
    }
}

/// The limits' flags on the command line: a frame over `--max-frame-size` is a usage error
/// (exit 64) naming the flag, before any device or asset is opened; `--max-buffer-bytes`
/// refuses an asset (exit 3) naming it; a scene of 20 lights renders its strongest 16 with
/// a warning (the renderer refuses more than 16), its strongest 3 under `--max-lights 3`.
#[test]
fn the_limits_have_flags_and_twenty_lights_render() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_triangle(dir.path(), "tri", &POSITIONS, |_| {});
    let out = dir.path().join("out");
    for extra in [&["--size", "16385x16"][..], &["--size", "16x16", "--max-frame-size", "8"]] {
        let o = lacquer().arg("render").arg(&p).args(["--turntable", "1", "--out"]).arg(&out).args(extra).output().unwrap();
        assert_eq!(o.status.code(), Some(64), "{extra:?}: {}", text(&o));
        assert!(stderr(&o).contains("over the frame limit") && stderr(&o).contains("--max-frame-size"), "{}", text(&o));
    }
    assert!(entries(&out).is_empty());
    let o = lacquer().arg("inspect").arg(&p).args(["--max-buffer-bytes", "16"]).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(stderr(&o).contains("--max-buffer-bytes") && stderr(&o).contains(&p.display().to_string()), "{}", text(&o));

    let lit = write_triangle(dir.path(), "lit", &POSITIONS, |g| {
        let lights: Vec<Value> = (0..20).map(|i| json!({ "type": "point", "intensity": i as f32 + 1.0 })).collect();
        g["extensionsUsed"] = json!(["KHR_lights_punctual"]);
        g["extensions"] = json!({ "KHR_lights_punctual": { "lights": lights } });
        let mut nodes = vec![g["nodes"][0].clone()];
        nodes.extend(
            (0..20)
                .map(|i| json!({ "translation": [0.0, 0.0, 2.0], "extensions": { "KHR_lights_punctual": { "light": i } } })),
        );
        g["nodes"] = json!(nodes);
        g["scenes"] = json!([{ "nodes": (0..21).collect::<Vec<_>>() }]);
    });
    let o = render_tiny(&lit, &out, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(stderr(&o).contains("the strongest 16 are kept, 4 dropped"), "{}", text(&o));
    assert_eq!(entries(&out), BTreeSet::from([frame_name(0)]));

    // --max-lights lowers it: the strongest 3 (intensities 18, 19, 20), in their order.
    let o = lacquer().arg("inspect").arg(&lit).args(["--json", "--max-lights", "3"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(stderr(&o).contains("20 punctual lights: the strongest 3 are kept, 17 dropped (--max-lights 3)"), "{}", text(&o));
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    let intensities: Vec<f64> =
        doc["scene"]["lights"].as_array().unwrap().iter().map(|l| l["intensity"].as_f64().unwrap()).collect();
    assert_eq!(intensities, [18.0, 19.0, 20.0], "{doc}");
    let out = dir.path().join("out3");
    let o = render_tiny(&lit, &out, &["--max-lights", "3"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(stderr(&o).contains("the strongest 3 are kept, 17 dropped (--max-lights 3)"), "{}", text(&o));
    assert_eq!(entries(&out), BTreeSet::from([frame_name(0)]));
    // Over the shader's array, or 0: a usage error naming the bound (64; validate's is 2).
    for n in ["17", "0", "x"] {
        let o = render_tiny(&lit, &dir.path().join("out-bad"), &["--max-lights", n]);
        assert_eq!(o.status.code(), Some(64), "--max-lights {n}: {}", text(&o));
        assert!(stderr(&o).contains("--max-lights") && stderr(&o).contains("from 1 to 16"), "{}", text(&o));
        let o = lacquer().arg("validate").arg(&lit).args(["--max-lights", n]).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "validate --max-lights {n}: {}", text(&o));
    }
    assert!(entries(&dir.path().join("out-bad")).is_empty());
}

/// The image size limits have flags, checked from the header by every decoder: a 4x4 PNG
/// texture is refused by `inspect` and `render` under `--max-image-side 3` and under
/// `--max-image-pixels 15` (exit 3, naming the file, its size and the flag, nothing
/// written) and read at 4 and 16 and at the defaults; a 128x128 EXR and a 32x16 HDR as
/// `--env` are refused under a side under theirs and under `--max-image-pixels 511`, and
/// render at the defaults.
#[test]
fn the_image_size_limits_have_flags_and_reach_every_decoder() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("t.png"));
    let p = write_triangle(dir.path(), "tex", &POSITIONS, |g| {
        g["images"] = json!([{ "uri": "t.png" }]);
        g["textures"] = json!([{ "source": 0 }]);
        g["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": 0 });
    });
    let out = dir.path().join("out");
    let refused = [
        (
            ["--max-image-side", "3"],
            "image 0 (t.png): its header declares 4x4 pixels, over the limit of 3 on a side (--max-image-side raises it",
        ),
        (
            ["--max-image-pixels", "15"],
            "image 0 (t.png): its header declares 4x4 pixels, over the limit of 15 pixels (--max-image-pixels raises it",
        ),
    ];
    for (flags, message) in refused {
        for command in ["inspect", "render"] {
            let o = if command == "inspect" {
                lacquer().arg("inspect").arg(&p).args(flags).output().unwrap()
            } else {
                render_tiny(&p, &out, &flags)
            };
            assert_eq!(o.status.code(), Some(3), "{command} {flags:?}: {}", text(&o));
            let err = stderr(&o);
            assert!(err.contains(&p.display().to_string()) && err.contains(message), "{command} {flags:?}: {err}");
        }
        assert!(entries(&out).is_empty(), "{:?}", entries(&out));
    }
    for flags in [&["--max-image-side", "4", "--max-image-pixels", "16"][..], &[]] {
        let o = lacquer().arg("inspect").arg(&p).arg("--json").args(flags).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{flags:?}: {}", text(&o));
        let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(doc["textures"][0]["width"].as_u64(), Some(4), "{doc}");
    }
    let o = render_tiny(&p, &out, &["--max-image-side", "4", "--max-image-pixels", "16"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(entries(&out), BTreeSet::from([frame_name(0)]));

    // Environments: an EXR (a 128x128 golden frame) and a Radiance HDR (32x16).
    let exr = root().join("samples/goldens/metal_rough_grid/frame_0000.exr");
    let hdr = dir.path().join("sky.hdr");
    let px = vec![image::Rgb([1.0f32, 0.5, 0.25]); 32 * 16];
    image::codecs::hdr::HdrEncoder::new(std::fs::File::create(&hdr).unwrap()).encode(&px, 32, 16).unwrap();
    let asset = write_triangle(dir.path(), "plain", &POSITIONS, |_| {});
    for (env, size, side) in [(&exr, "128x128", "64"), (&hdr, "32x16", "31")] {
        let env_arg = env.to_str().unwrap();
        for (flag, value, over) in [
            ("--max-image-side", side, format!("over the limit of {side} on a side")),
            ("--max-image-pixels", "511", "over the limit of 511 pixels".to_string()),
        ] {
            let out = dir.path().join("env-out");
            let o = render_tiny(&asset, &out, &["--env", env_arg, flag, value]);
            assert_eq!(o.status.code(), Some(3), "{env_arg} {flag}: {}", text(&o));
            let err = stderr(&o);
            let says = format!("its header declares {size} pixels, {over} ({flag} raises it");
            assert!(err.contains(env_arg) && err.contains(&says), "{env_arg} {flag}: {err}");
            assert!(entries(&out).is_empty(), "{:?}", entries(&out));
        }
        let out = dir.path().join(format!("env-{side}"));
        let o = render_tiny(&asset, &out, &["--env", env_arg]);
        assert_eq!(o.status.code(), Some(0), "{env_arg}: {}", text(&o));
        assert_eq!(entries(&out), BTreeSet::from([frame_name(0)]));
    }
    // 0 is no limit a user means: a usage error naming the flag.
    let o = lacquer().arg("inspect").arg(&p).args(["--max-image-side", "0"]).output().unwrap();
    assert_eq!(o.status.code(), Some(64), "{}", text(&o));
    assert!(stderr(&o).contains("--max-image-side"), "{}", text(&o));
}

#[test]
fn texture_outside_the_asset_folder_is_read_when_allowed() {
    let dir = tempfile::tempdir().unwrap();
    let p = outside_texture_fixture(dir.path());
    write_png(&dir.path().join("outside.png"));
    let out = dir.path().join("out");
    let o = render_tiny(&p, &out, &["--allow-outside-textures"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(entries(&out), BTreeSet::from([frame_name(0)]));
    let f = read_exr(&out.join(frame_name(0)));
    assert_eq!((f.width, f.height), (16, 16));

    // inspect reads the texture's pixels: 4x4.
    let o = lacquer().arg("inspect").arg(&p).args(["--json", "--allow-outside-textures"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    let t = &doc["textures"][0];
    assert_eq!((t["width"].as_u64(), t["height"].as_u64()), (Some(4), Some(4)), "{doc}");

    // Allowed but missing: still bad input, naming the path.
    std::fs::remove_file(dir.path().join("outside.png")).unwrap();
    let out = dir.path().join("out2");
    let o = render_tiny(&p, &out, &["--allow-outside-textures"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(stderr(&o).contains("outside.png"), "{}", text(&o));
    assert!(entries(&out).is_empty(), "{:?}", entries(&out));
}

// ---------------------------------------------------------------------------------------
// Usage and device errors
// ---------------------------------------------------------------------------------------

fn expect_usage(args: &[&str], mention: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = lacquer().arg("render").args(args).arg("--out").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(64), "{args:?}: {}", text(&o));
    assert!(stderr(&o).contains(mention), "{args:?}: stderr does not mention `{mention}`: {}", text(&o));
    assert!(entries(&out).is_empty(), "{args:?} wrote {:?}", entries(&out));
}

#[test]
fn zero_size_is_a_usage_error() {
    expect_usage(&["--size", "0x5", "--turntable", "1"], "0x5");
    expect_usage(&["--size", "64", "--turntable", "1"], "64");
}

#[test]
fn frames_past_the_turntable_are_a_usage_error() {
    expect_usage(&["--turntable", "4", "--frames", "5-9", "--size", "8x8"], "5-9");
    expect_usage(&["--turntable", "4", "--frames", "4", "--size", "8x8"], "4");
    expect_usage(&["--turntable", "0", "--size", "8x8"], "turntable");
}

#[test]
fn reversed_frames_are_a_usage_error() {
    expect_usage(&["--turntable", "4", "--frames", "3-1", "--size", "8x8"], "3-1");
}

#[test]
fn unknown_adapter_is_a_device_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = lacquer()
        .args(["render", "--turntable", "1", "--size", "8x8", "--adapter", "no-such-gpu", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(4), "{}", text(&o));
    let err = stderr(&o);
    assert!(err.contains("no-such-gpu"), "{}", text(&o));
    assert!(err.contains("mesa-vulkan-drivers"), "{}", text(&o));
    assert!(entries(&out).is_empty(), "{:?}", entries(&out));
}

#[test]
fn unwritable_output_is_an_output_error() {
    let dir = tempfile::tempdir().unwrap();
    // --out is a regular file.
    let file = dir.path().join("a_file");
    std::fs::write(&file, "x").unwrap();
    let o = lacquer().args(["render", "--turntable", "1", "--size", "8x8", "--out"]).arg(&file).output().unwrap();
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    assert!(stderr(&o).contains(&file.display().to_string()), "{}", text(&o));
    let o = lacquer().arg("compile").arg(root().join("samples/textured_normal.glb")).arg("--out").arg(&file).output().unwrap();
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    assert!(stderr(&o).contains(&file.display().to_string()), "{}", text(&o));

    // Frame 1's name is taken by a folder: frame 0 is written, frame 1 fails, no
    // temporary file is left behind.
    let out = dir.path().join("frames");
    std::fs::create_dir_all(out.join(frame_name(1))).unwrap();
    let o = lacquer().args(["render", "--turntable", "3", "--size", "8x8", "--out"]).arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    let blocked = out.join(frame_name(1)).display().to_string();
    assert!(stderr(&o).contains(&blocked), "{}", text(&o));
    let left = entries(&out);
    assert!(left.iter().all(|f| !f.ends_with(".tmp")), "temporary files left: {left:?}");
    assert!(!left.contains(&frame_name(2)), "frame 2 written after frame 1 failed: {left:?}");
    if left.contains(&frame_name(0)) {
        let f = read_exr(&out.join(frame_name(0)));
        assert_eq!((f.width, f.height), (8, 8));
    }
}

// ---------------------------------------------------------------------------------------
// inspect and the JSON Schema
// ---------------------------------------------------------------------------------------

fn schema_path() -> PathBuf {
    root().join("schemas/lacquer-material.schema.json")
}

fn validator() -> &'static jsonschema::Validator {
    static V: OnceLock<jsonschema::Validator> = OnceLock::new();
    V.get_or_init(|| {
        let schema: Value = serde_json::from_str(&std::fs::read_to_string(schema_path()).unwrap()).unwrap();
        jsonschema::validator_for(&schema).unwrap_or_else(|e| panic!("the schema does not compile: {e}"))
    })
}

fn schema_errors(doc: &Value) -> Vec<String> {
    validator().iter_errors(doc).map(|e| format!("{} at {}", e, e.instance_path)).collect()
}

/// The JSON chunk of a GLB.
fn glb_json(path: &Path) -> Value {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..4], b"glTF", "{}", path.display());
    let len = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    assert_eq!(&b[16..20], b"JSON");
    serde_json::from_slice(&b[20..20 + len]).unwrap()
}

fn inspect_json(path: &Path, extra: &[&str]) -> Value {
    let o = lacquer().arg("inspect").arg(path).arg("--json").args(extra).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "inspect {}: {}", path.display(), text(&o));
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("inspect {} --json: {e}\n{}", path.display(), text(&o)))
}

#[test]
fn inspect_json_validates_and_keeps_the_clearcoat_factors() {
    let path = root().join("samples/clearcoat_sweep.glb");
    let doc = inspect_json(&path, &[]);
    let errors = schema_errors(&doc);
    assert!(errors.is_empty(), "inspect output breaks the schema: {errors:#?}");

    // The check can fail: a roughness that is a string does not validate.
    let mut broken = doc.clone();
    broken["materials"][0]["layers"][0]["surface"]["roughness"] = json!("rough");
    assert!(!validator().is_valid(&broken), "the schema accepts a string roughness");
    let mut broken = doc.clone();
    broken["materials"][0]["layers"][0]["surface"]["roughnes"] = json!(0.5);
    assert!(!validator().is_valid(&broken), "the schema accepts an unknown field");

    let file = glb_json(&path);
    let file_materials = file["materials"].as_array().unwrap();
    let materials = doc["materials"].as_array().unwrap();
    assert_eq!(materials.len(), 5);
    assert_eq!(file_materials.len(), 5);
    for (m, fm) in materials.iter().zip(file_materials) {
        assert_eq!(m["name"], fm["name"]);
        let factor = fm["extensions"]["KHR_materials_clearcoat"]["clearcoatFactor"].as_f64().unwrap_or(0.0);
        let layers = m["layers"].as_array().unwrap();
        let coat = match layers.len() {
            2 => Some(&layers[0]),
            1 => None,
            n => panic!("{} has {n} layers: {m}", m["name"]),
        };
        let density = coat.map_or(0.0, |c| c["macro"]["density"].as_f64().unwrap_or_else(|| panic!("{c}")));
        assert!((density - factor).abs() < 1e-6, "{}: coat density {density}, clearcoatFactor {factor}", m["name"]);
        if factor > 0.0 {
            assert!(coat.is_some(), "{}: clearcoatFactor {factor} but no coat layer", m["name"]);
        }
    }
}

fn khronos_files() -> Vec<PathBuf> {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/khronos-materials"));
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "gltf"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "only {} files in {}", files.len(), dir.display());
    files
}

#[test]
fn inspect_materials_only_validates_on_the_khronos_files() {
    let mut failures = Vec::new();
    // With --materials-only, and without it: the files have no buffers, so inspect falls
    // back to their materials and warns.
    for (path, flags) in
        khronos_files().into_iter().flat_map(|p| [(p.clone(), vec!["--materials-only", "--json"]), (p, vec!["--json"])])
    {
        let o = lacquer().arg("inspect").arg(&path).args(&flags).output().unwrap();
        if o.status.code() != Some(0) {
            failures.push(format!("{} {flags:?}: {}", path.display(), text(&o)));
            continue;
        }
        if flags.len() == 1 && !stderr(&o).contains("resources-missing") {
            failures.push(format!("{}: no warning that the buffers are missing: {}", path.display(), text(&o)));
        }
        let doc: Value = match serde_json::from_slice(&o.stdout) {
            Ok(d) => d,
            Err(e) => {
                failures.push(format!("{}: not JSON: {e}", path.display()));
                continue;
            }
        };
        let errors = schema_errors(&doc);
        if !errors.is_empty() {
            failures.push(format!(
                "{}: {} schema errors, first: {:?}",
                path.display(),
                errors.len(),
                &errors[..errors.len().min(3)]
            ));
        }
        let file: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let n = file["materials"].as_array().map_or(0, Vec::len);
        let got = doc["materials"].as_array().map_or(0, Vec::len);
        if got != n {
            failures.push(format!("{}: {got} materials, the file has {n}", path.display()));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

/// `inspect` (text) lists `material {i} `{name}``, one per material of the file.
fn check_text_inspect(path: &Path, file: &Value, extra: &[&str]) -> Result<(), String> {
    let o = lacquer().arg("inspect").arg(path).args(extra).output().unwrap();
    if o.status.code() != Some(0) {
        return Err(format!("{}: {}", path.display(), text(&o)));
    }
    let stdout = String::from_utf8_lossy(&o.stdout);
    for (i, m) in file["materials"].as_array().into_iter().flatten().enumerate() {
        let wanted = match m["name"].as_str() {
            Some(name) => format!("material {i} `{name}`"),
            None => format!("material {i} `"),
        };
        if !stdout.contains(&wanted) {
            return Err(format!("{}: no line `{wanted}`:\n{stdout}", path.display()));
        }
    }
    Ok(())
}

#[test]
fn inspect_text_lists_every_material() {
    let mut failures = Vec::new();
    for name in ["metal_rough_grid.glb", "clearcoat_sweep.glb", "textured_normal.glb"] {
        let path = root().join("samples").join(name);
        if let Err(e) = check_text_inspect(&path, &glb_json(&path), &[]) {
            failures.push(e);
        }
    }
    for path in khronos_files() {
        let file: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        if let Err(e) = check_text_inspect(&path, &file, &["--materials-only"]) {
            failures.push(e);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

// ---------------------------------------------------------------------------------------
// compile
// ---------------------------------------------------------------------------------------

struct Compiled {
    stats: Vec<Value>,
    wgsl: Vec<String>,
}

fn compile(asset: &str) -> Compiled {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("shaders");
    let path = root().join("samples").join(asset);
    let o = lacquer().arg("compile").arg(&path).arg("--out").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "compile {asset}: {}", text(&o));
    let n = glb_json(&path)["materials"].as_array().unwrap().len();
    let files = entries(&out);
    let wgsl: BTreeSet<_> = files.iter().filter(|f| f.ends_with(".wgsl")).cloned().collect();
    let json: BTreeSet<_> = files.iter().filter(|f| f.ends_with(".json") && *f != "stats.json").cloned().collect();
    assert_eq!(wgsl.len(), n, "{asset}: {n} materials, .wgsl files {wgsl:?}");
    assert_eq!(json.len(), n, "{asset}: {n} materials, .json files {json:?}");
    assert!(files.contains("stats.json"), "{files:?}");
    assert_eq!(files.len(), 2 * n + 1, "{asset}: unexpected files (temporary?) in {files:?}");

    let all: Value = serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap();
    let all = all.as_array().expect("stats.json is an array").clone();
    assert_eq!(all.len(), n);
    let mut stats = Vec::new();
    let mut shaders = Vec::new();
    for s in &all {
        let shader = s["shader"].as_str().unwrap_or_else(|| panic!("{s}"));
        assert!(wgsl.contains(shader), "{shader} is not among {wgsl:?}");
        let stem = shader.strip_suffix(".wgsl").unwrap();
        let own: Value = serde_json::from_str(&std::fs::read_to_string(out.join(format!("{stem}.json"))).unwrap()).unwrap();
        assert_eq!(&own, s, "{stem}.json differs from its entry in stats.json");
        assert!(s["naga_expressions"].as_u64().unwrap() > 0, "{s}");
        assert!(s["spirv_instructions"].as_u64().unwrap() > 0, "{s}");
        let source = std::fs::read_to_string(out.join(shader)).unwrap();
        assert!(source.contains("@fragment"), "{shader} has no fragment entry point");
        stats.push(s.clone());
        shaders.push(source);
    }
    Compiled { stats, wgsl: shaders }
}

/// The `texture_2d` bindings declared in the material's group.
fn material_textures(wgsl: &str) -> usize {
    let group = format!("@group({})", lacquer_compiler::interface::material::GROUP);
    wgsl.lines().filter(|l| l.contains(&group) && l.contains("texture_2d")).count()
}

#[test]
fn compile_textured_sample_binds_three_textures() {
    let c = compile("textured_normal.glb");
    assert_eq!(c.stats.len(), 1);
    let s = &c.stats[0];
    // Its three textures, and the lighting's four (the DFG LUT, the pre-filtered
    // environment, the irradiance and the default light's shadow map: samples in the
    // functions the entry point calls).
    assert_eq!(s["texture_samples"], 7, "{s}");
    assert_eq!(s["textures"].as_array().map(Vec::len), Some(3), "{s}");
    assert_eq!(material_textures(&c.wgsl[0]), 3, "{}", c.wgsl[0]);
}

#[test]
fn compile_constant_grid_binds_no_textures() {
    let c = compile("metal_rough_grid.glb");
    assert_eq!(c.stats.len(), 25);
    for (s, wgsl) in c.stats.iter().zip(&c.wgsl) {
        // The lighting's samples alone: DFG, environment, the irradiance, which the metals
        // too read for their multiple-scattering lobe though they lose the diffuse, and the
        // default light's shadow map.
        assert_eq!(s["texture_samples"], 4, "{s}");
        assert_eq!(material_textures(wgsl), 0, "{} binds material textures", s["material"]);
    }
    // 25 materials that differ only in values share variants, their values in a uniform;
    // the passes split them only where a value removes code: the metals' diffuse lobe
    // (black-albedo-no-diffuse) and the roughest dielectrics' direct GGX
    // (rough-bottom-no-specular).
    let mut members: std::collections::BTreeMap<String, usize> = Default::default();
    for s in &c.stats {
        *members.entry(s["variant"].to_string()).or_default() += 1;
    }
    // 19 dielectrics and metals in between, 5 metals, and the one dielectric at roughness 1
    // (which shares its variant with the default material, not listed).
    let mut counts: Vec<usize> = members.values().copied().collect();
    counts.sort();
    assert_eq!(counts, [1, 5, 19], "{members:?}");
    assert!(c.wgsl.iter().all(|w| w.contains("var<uniform> params")));
}

#[test]
fn compile_bad_input_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mut positions = POSITIONS;
    positions[0][0] = f32::INFINITY;
    let p = write_triangle(dir.path(), "tri", &positions, |_| {});
    let out = dir.path().join("shaders");
    let o = lacquer().arg("compile").arg(&p).arg("--out").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(stderr(&o).contains(&p.display().to_string()), "{}", text(&o));
    assert!(entries(&out).is_empty(), "{:?}", entries(&out));
}

// ---------------------------------------------------------------------------------------
// schema
// ---------------------------------------------------------------------------------------

#[test]
fn schema_prints_the_checked_in_file() {
    let o = run(["schema"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let checked_in = std::fs::read(schema_path()).unwrap();
    assert!(
        o.stdout == checked_in,
        "`lacquer schema` differs from {} ({} vs {} bytes)",
        schema_path().display(),
        o.stdout.len(),
        checked_in.len()
    );
}

// ---------------------------------------------------------------------------------------
// Environment lighting from a file
// ---------------------------------------------------------------------------------------

/// A uniform equirectangular environment of `value`, as EXR.
fn write_uniform_env(path: &Path, value: f32) {
    use exr::prelude::*;
    let channels = SpecificChannels::rgba(|_: Vec2<usize>| (value, value, value, 1.0f32));
    Image::from_channels((64, 32), channels).write().to_file(path).unwrap();
}

#[test]
fn an_exr_environment_lights_the_scene_and_shows_behind_it() {
    let dir = tempfile::tempdir().unwrap();
    let env = dir.path().join("grey.exr");
    write_uniform_env(&env, 0.25);
    let mut means = Vec::new();
    for value in [0.25f32, 1.0] {
        write_uniform_env(&env, value);
        let out = dir.path().join(format!("frames-{value}"));
        let o = lacquer()
            .args(["render", "--turntable", "1", "--size", "32x32", "--env"])
            .arg(&env)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        let f = read_exr(&out.join(frame_name(0)));
        // A corner shows the backdrop: the uniform environment itself.
        let corner = f.rgba[0];
        for c in &corner[..3] {
            assert!((c - value).abs() < 0.01 * value.max(1.0), "backdrop {corner:?} for an environment of {value}");
        }
        let mean = f.rgba.iter().map(|p| p[0] + p[1] + p[2]).sum::<f32>() / f.rgba.len() as f32;
        means.push(mean);
    }
    // Four times the light, (about) four times the picture: the default directional light
    // adds a fixed part, so the ratio sits between 2 and 4.
    let ratio = means[1] / means[0];
    assert!(ratio > 2.0 && ratio <= 4.01, "brightness ratio {ratio} for 4x the environment");
}

#[test]
fn an_environment_that_is_not_an_image_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let env = dir.path().join("studio.hdr");
    std::fs::write(&env, "not radiance").unwrap();
    let out = dir.path().join("out");
    let o = lacquer()
        .args(["render", "--turntable", "1", "--size", "16x16", "--env"])
        .arg(&env)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(stderr(&o).contains("studio.hdr"), "{}", text(&o));
    assert!(entries(&out).is_empty());
}

#[test]
fn native_material_documents_validate_against_the_schema() {
    // The documented example, and every talk material's layers written as a document.
    let example: Value =
        serde_json::from_str(&std::fs::read_to_string(root().join("importer/tests/data/material-document.json")).unwrap())
            .unwrap();
    assert_eq!(schema_errors(&example), Vec::<String>::new());
    let o = run(["inspect", "samples/talk_materials.glb", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(schema_errors(&doc), Vec::<String>::new());
    // The schema refuses what the importer refuses: an unknown field in a layer.
    let mut broken = example.clone();
    broken["materials"][0]["layers"][0]["medium"]["albedoo"] = serde_json::json!([1, 1, 1]);
    assert!(!schema_errors(&broken).is_empty(), "a misspelt field passes the schema");
}

#[test]
fn compile_json_times_every_material_full_screen_at_one_and_at_four_samples() {
    // ext_volume refracts: its timed shaders read a single-sampled depth buffer at one
    // sample per pixel, a multisampled one at four.
    for samples in ["1", "4"] {
        let o = run(["compile", "samples/ext_volume.glb", "--json", "--timing-frames", "1", "--timing-samples", samples]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        assert!(stderr(&o).contains(&format!("{samples} sample(s) per pixel")), "{}", stderr(&o));
        let expected: u64 = samples.parse().unwrap();
        let all: Value = serde_json::from_slice(&o.stdout).unwrap();
        let all = all.as_array().expect("a list of materials");
        assert!(all.len() >= 2, "{all:?}");
        for m in all {
            let (big, small) = (m["frame_ms_1080p"].as_f64().unwrap(), m["frame_ms_512"].as_f64().unwrap());
            // Both sizes were timed (their ratio is the benchmark's business: under load a
            // single timed frame can come out in either order).
            assert!(
                small > 0.0 && big > 0.0 && small.is_finite() && big.is_finite(),
                "{}: {big} ms at 1920x1080, {small} ms at 512x512",
                m["material"]
            );
            assert_eq!(m["frame_samples"].as_u64(), Some(expected), "{m}");
        }
    }
    let o = run(["compile", "samples/ext_volume.glb", "--json", "--timing-samples", "2"]);
    assert_eq!(o.status.code(), Some(64), "{}", text(&o));
    assert!(stderr(&o).contains("1 or 4 (what every device draws)"), "{}", stderr(&o));
}

/// The channel names of an EXR's first part.
fn exr_channels(path: &Path) -> Vec<String> {
    let meta = exr::meta::MetaData::read_from_file(path, false).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    meta.headers[0].channels.list.iter().map(|c| c.name.to_string()).collect()
}

#[test]
fn render_writes_the_aovs_asked_for_and_no_others() {
    let dir = tempfile::tempdir().unwrap();
    let frame = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let o = lacquer()
            .args(["render", "--turntable", "4", "--frames", "1-1", "--size", "48x32", "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        (out.join("frame_0001.exr"), stderr(&o))
    };
    let (plain, log) = frame("plain", &[]);
    assert_eq!(exr_channels(&plain), ["A", "B", "G", "R"]);
    assert!(!log.contains("render pass aov"), "{log}");
    let (depth, _) = frame("depth", &["--aov", "depth"]);
    assert_eq!(exr_channels(&depth), ["A", "B", "G", "R", "Z"]);
    let (both, log) = frame("both", &["--aov", "depth", "--aov", "normal"]);
    assert_eq!(exr_channels(&both), ["A", "B", "G", "N.X", "N.Y", "N.Z", "R", "Z"]);
    // Z is 32-bit float: infinity where nothing is hit (the corners), finite on the grid.
    let z = exr_z(&both);
    assert!(z[0].is_infinite() && z.iter().any(|d| d.is_finite() && *d > 0.0), "Z: {:?}", &z[..8]);
    assert!(log.contains("render pass aov") || log.contains("not timed"), "{log}");
    // The beauty is the same with or without AOVs.
    assert_eq!(read_exr(&plain).rgba, read_exr(&both).rgba, "asking for AOVs changed the beauty");
    let o = run(["render", "--out", "/tmp/never", "--aov", "albedo"]);
    assert_eq!(o.status.code(), Some(64), "{}", text(&o));
}

/// The Z AOV of an EXR.
fn exr_z(path: &Path) -> Vec<f32> {
    use exr::prelude::{ReadChannels, ReadLayers};
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .unwrap();
    let z = image.layer_data.channel_data.list.iter().find(|c| c.name.to_string() == "Z").expect("a Z channel");
    let exr::prelude::FlatSamples::F32(z) = &z.sample_data else { panic!("Z is not 32-bit float") };
    z.clone()
}

#[test]
fn the_aovs_of_an_alpha_masked_material_have_its_holes() {
    // One triangle facing the camera, alpha-masked: below the cutoff it is not there, in the
    // beauty or in Z; above, Z has it.
    let dir = tempfile::tempdir().unwrap();
    let z_of = |alpha: f32| {
        let asset = dir.path().join(format!("masked{alpha}.gltf"));
        let gltf = json!({
            "asset": { "version": "2.0" },
            "buffers": [{ "byteLength": 36, "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA" }],
            "bufferViews": [{ "buffer": 0, "byteLength": 36 }],
            "accessors": [{ "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0] }],
            "materials": [{ "name": "leaf", "alphaMode": "MASK", "alphaCutoff": 0.5, "doubleSided": true,
                            "pbrMetallicRoughness": { "baseColorFactor": [0.2, 0.8, 0.2, alpha] } }],
            "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "material": 0 }] }],
            "nodes": [{ "mesh": 0 }],
            "scenes": [{ "nodes": [0] }],
            "scene": 0
        });
        std::fs::write(&asset, serde_json::to_vec(&gltf).unwrap()).unwrap();
        let out = dir.path().join(format!("out{alpha}"));
        let o = lacquer()
            .arg("render")
            .arg(&asset)
            .args(["--turntable", "1", "--size", "16x16", "--aov", "depth", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        exr_z(&out.join("frame_0000.exr"))
    };
    let hits = |z: &[f32]| z.iter().filter(|d| d.is_finite()).count();
    assert!(hits(&z_of(1.0)) > 20, "the kept triangle is in Z");
    assert_eq!(hits(&z_of(0.2)), 0, "the masked-out triangle is in Z");
}

#[test]
fn aovs_render_for_every_transmission_path() {
    // The talk's materials blend, blend dual-source and refract: each shader's AOV entry
    // point builds beside its own.
    let dir = tempfile::tempdir().unwrap();
    let o = lacquer()
        .args([
            "render",
            "samples/talk_materials.glb",
            "--turntable",
            "4",
            "--frames",
            "0-0",
            "--size",
            "48x48",
            "--aov",
            "depth",
            "--aov",
            "normal",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let z = exr_z(&dir.path().join("frame_0000.exr"));
    assert!(z.iter().filter(|d| d.is_finite()).count() > 200, "the talk's materials are in Z");
}

/// `--env` goes through the importer's file-access policy: a FIFO is refused from its
/// metadata (no read blocks), a folder named like an image too.
#[cfg(unix)]
#[test]
fn an_environment_that_is_a_fifo_or_a_folder_is_refused_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("sky.exr");
    let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let folder = dir.path().join("sky.hdr");
    std::fs::create_dir(&folder).unwrap();
    for (env, kind) in [(&fifo, "a FIFO"), (&folder, "a folder")] {
        let out = dir.path().join("out");
        let t = std::time::Instant::now();
        let o = render_tiny(&root().join("samples/ext_texture_transform.glb"), &out, &["--env", env.to_str().unwrap()]);
        assert!(t.elapsed() < std::time::Duration::from_secs(20), "{:?}", t.elapsed());
        assert_eq!(o.status.code(), Some(3), "{}", text(&o));
        assert!(stderr(&o).contains(&format!("which is {kind}, not a regular file")), "{}", text(&o));
        assert!(entries(&out).is_empty(), "{:?}", entries(&out));
    }
}

#[test]
fn an_environment_whose_header_claims_too_many_pixels_is_refused_before_decoding() {
    // 2097152 x 128 in its header (4 GiB as f32 texels), 32 KB on disk.
    let huge = root().join("importer/tests/data/fuzz/exr-data-window-2097152-wide.exr");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let env = huge.to_str().unwrap();
    let o = render_tiny(&root().join("samples/ext_texture_transform.glb"), &out, &["--env", env]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let err = stderr(&o);
    assert!(err.contains(env) && err.contains("2097152x128 pixels, over the limit of 16384 on a side"), "{err}");
    assert!(entries(&out).is_empty(), "{:?}", entries(&out));
}

// ---------------------------------------------------------------------------------------
// The reference renderer and the accuracy benchmark on the command line
// ---------------------------------------------------------------------------------------

#[test]
fn render_reference_writes_the_mean_its_variance_and_coverage() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ref");
    let o = lacquer()
        .args(["render", "--reference", "--spp", "4", "--turntable", "4", "--frames", "1-1", "--size", "24x16", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let path = out.join(frame_name(1));
    let channels = exr_channels(&path);
    for c in ["R", "G", "B", "A", "variance.R", "variance.G", "variance.B", "coverage"] {
        assert!(channels.iter().any(|x| x == c), "{c} missing from {channels:?}");
    }
    let f = read_exr(&path);
    assert_eq!((f.width, f.height), (24, 16));
    assert!(f.rgba.iter().all(|p| p.iter().all(|v| v.is_finite() && *v >= 0.0)));
    assert!(f.rgba.iter().any(|p| p[0] > 0.0), "a black reference frame");
}

#[test]
fn reference_settings_that_cannot_be_honoured_are_usage_errors_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let cases: [(&[&str], &str); 5] = [
        (&["--reference", "--spp", "0"], "--spp"),
        (&["--reference", "--spp", "100", "--noise", "0.01"], "--noise"),
        (&["--reference", "--noise", "1.5"], "--noise"),
        (&["--spp", "8"], "--spp"),
        (&["--reference", "--aov", "depth"], "--aov"),
    ];
    for (args, flag) in cases {
        let o = lacquer().args(["render", "--size", "8x8", "--out"]).arg(&out).args(args).output().unwrap();
        assert_eq!(o.status.code(), Some(64), "{args:?}: {}", text(&o));
        assert!(stderr(&o).contains(flag), "{args:?} does not name {flag}: {}", text(&o));
    }
    assert!(entries(&out).is_empty(), "a refused render wrote {:?}", entries(&out));
}

#[test]
fn the_reference_refuses_what_it_cannot_represent_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let o = lacquer()
        .args(["render", "samples/ext_iridescence.glb", "--reference", "--spp", "1", "--size", "8x8", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(stderr(&o).contains("thin-film") && stderr(&o).contains("ext_iridescence.glb"), "{}", text(&o));
    assert!(entries(&out).is_empty());
}

#[test]
fn bench_accuracy_refuses_an_unknown_setting() {
    let o = run(["bench", "--accuracy", "--setting", "msaa-3"]);
    assert_eq!(o.status.code(), Some(64), "{}", text(&o));
    assert!(stderr(&o).contains("--setting msaa-3") && stderr(&o).contains("msaa-1"), "{}", text(&o));
}

#[test]
fn inspect_lists_units_bounds_environment_lights_and_cameras() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("scene.usda");
    std::fs::write(
        &p,
        r#"#usda 1.0
(
    metersPerUnit = 0.01
    upAxis = "Z"
)
def Mesh "tri" {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, 0, 0), (100, 0, 0), (0, 100, 0)]
}
def DistantLight "sun" {
    float inputs:intensity = 2
    bool inputs:normalize = 1
}
def DomeLight "sky" {
    float inputs:intensity = 0.5
}
def Camera "cam" {
    float focalLength = 50
    float verticalAperture = 24
    double3 xformOp:translate = (0, 0, 500)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
"#,
    )
    .unwrap();
    let doc = inspect_json(&p, &[]);
    let errors = schema_errors(&doc);
    assert!(errors.is_empty(), "inspect --json against the checked-in schema: {errors:?}");
    let s = &doc["scene"];
    assert_eq!(s["units"], serde_json::json!({"meters_per_unit": 0.01, "up_axis": "Z"}), "{s}");
    // Z up, centimetres: the triangle's 100 units along Y are 1 m along -Z in Lacquer's frame.
    let b = &s["bounds"];
    assert!((b[0][2].as_f64().unwrap() + 1.0).abs() < 1e-5 && (b[1][0].as_f64().unwrap() - 1.0).abs() < 1e-5, "{b}");
    assert_eq!(s["environment"], "uniform (0.5, 0.5, 0.5)");
    assert_eq!(s["lights"][0]["name"], "/sun");
    assert_eq!(s["lights"][0]["kind"], "directional");
    assert_eq!(s["lights"][0]["unit"], "lux");
    assert_eq!(s["lights"][0]["intensity"], 2.0);
    let cam = &s["cameras"][0];
    assert_eq!(cam["name"], "/cam");
    let fov = cam["yfov_degrees"].as_f64().unwrap();
    assert!((fov - 2.0 * (12.0f64 / 50.0).atan().to_degrees()).abs() < 1e-3, "{cam}");
    let o = lacquer().arg("inspect").arg(&p).output().unwrap();
    let t = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "units: 0.01 m per unit, Z up",
        "bounds: ",
        "environment: uniform",
        "light `/sun`: directional 2 lux",
        "camera `/cam`",
    ] {
        assert!(t.contains(needle), "{needle:?} in:\n{t}");
    }
}

#[test]
fn a_gltf_material_variant_is_listed_selected_and_a_missing_one_named() {
    let dir = tempfile::tempdir().unwrap();
    let asset = write_triangle(dir.path(), "variants", &POSITIONS, |g| {
        g["materials"].as_array_mut().unwrap().push(json!({"name": "blue plastic"}));
        g["extensionsUsed"] = json!(["KHR_materials_variants"]);
        g["extensions"] = json!({"KHR_materials_variants": {"variants": [{"name": "red"}, {"name": "blue"}]}});
        g["meshes"][0]["primitives"][0]["extensions"] =
            json!({"KHR_materials_variants": {"mappings": [{"material": 1, "variants": [1]}]}});
    });
    let o = run(["inspect".as_ref(), asset.as_os_str()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("material variants (--variant NAME): `red`, `blue`"), "{}", text(&o));
    let o = run(["inspect".as_ref(), asset.as_os_str(), "--json".as_ref()]);
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["material_variants"], json!(["red", "blue"]));
    let out = dir.path().join("out");
    let o = render_tiny(&asset, &out, &["--variant", "blue"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = render_tiny(&asset, &dir.path().join("out2"), &["--variant", "green"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let err = stderr(&o);
    assert!(err.contains("no material variant \"green\"") && err.contains("\"red\", \"blue\""), "{err}");
    assert!(entries(&dir.path().join("out2")).is_empty());
}

#[test]
fn camera_elevation_and_fov_shape_the_frames() {
    let dir = tempfile::tempdir().unwrap();
    let asset = write_two_camera_triangle(dir.path());
    let render = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let o = lacquer()
            .arg("render")
            .arg(&asset)
            .args(["--turntable", "2", "--size", "16x16", "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{extra:?}: {}", text(&o));
        [0, 1].map(|n| read_exr(&out.join(frame_name(n))))
    };
    let centre = |f: &Frame| f.rgba[(f.height / 2) * f.width + f.width / 2];
    let red = |p: [f32; 4]| p[0] > 3.0 * p[1];
    let ahead = render("ahead", &["--camera", "first"]);
    assert!(red(centre(&ahead[0])), "{:?}", centre(&ahead[0]));
    assert_eq!(ahead[0].rgba, ahead[1].rgba, "every frame from the camera");
    let aside = render("aside", &["--camera", "aside"]);
    assert!(!red(centre(&aside[0])), "the camera beside the triangle sees none of it: {:?}", centre(&aside[0]));
    // The orbit: straight above (the triangle edge-on, no red at the centre), the default
    // 15 degrees, and a narrow field of view that still frames it.
    let orbit = render("orbit", &[]);
    let above = render("above", &["--elevation", "90"]);
    assert!(above[0].rgba.iter().flatten().all(|c| c.is_finite()));
    assert_ne!(above[0].rgba, orbit[0].rgba);
    let narrow = render("narrow", &["--fov", "10"]);
    assert!(red(centre(&narrow[0])));
    assert_ne!(narrow[0].rgba, orbit[0].rgba);
    // A camera the asset lacks: exit 3 naming those it has; orbit flags with --camera and
    // out-of-range angles: usage errors.
    let o = render_tiny(&asset, &dir.path().join("none"), &["--camera", "front"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(stderr(&o).contains("no camera \"front\"; the asset has \"ahead\", \"aside\""), "{}", text(&o));
    let asset_arg = asset.to_str().unwrap();
    expect_usage(&[asset_arg, "--camera", "first", "--fov", "30"], "--fov is a setting of the orbit, not of --camera");
    expect_usage(&[asset_arg, "--elevation", "91"], "elevation \"91\" is not a number of degrees from -90 to 90");
    expect_usage(&[asset_arg, "--fov", "0"], "field of view \"0\" is not a number of degrees above 0 and below 180");
}

/// An opaque triangle half behind a blended one (alpha 0.4): the two meshes share the
/// triangle's accessors.
fn write_two_triangles(dir: &Path) -> PathBuf {
    write_triangle(dir, "two", &POSITIONS, |g| {
        g["meshes"] = json!([
            {"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]},
            {"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 1}]},
        ]);
        g["materials"].as_array_mut().unwrap().push(json!({
            "name": "blue film", "alphaMode": "BLEND",
            "pbrMetallicRoughness": {"baseColorFactor": [0.1, 0.2, 0.9, 0.4], "metallicFactor": 0.0, "roughnessFactor": 0.5}
        }));
        g["nodes"] = json!([{"mesh": 0, "translation": [-0.3, 0.0, -0.5]}, {"mesh": 1, "translation": [0.3, 0.0, 0.0]}]);
        g["scenes"][0]["nodes"] = json!([0, 1]);
    })
}

#[test]
fn a_transparent_background_is_a_holdout_that_composites_over_anything() {
    let dir = tempfile::tempdir().unwrap();
    let asset = write_two_triangles(dir.path());
    let render = |name: &str, background: &str| {
        let out = dir.path().join(name);
        let o = lacquer()
            .arg("render")
            .arg(&asset)
            .args(["--turntable", "1", "--size", "32x32", "--background", background, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{background}: {}", text(&o));
        read_exr(&out.join(frame_name(0)))
    };
    let holdout = render("transparent", "transparent");
    // Over two different colours the transparent frame, composited (colour + (1 - alpha)
    // x behind), is what a render over that colour gives.
    for (name, behind) in [("grey", [0.5f32, 0.5, 0.5]), ("orange", [1.0, 0.25, 0.0])] {
        let solid = render(name, &format!("{},{},{}", behind[0], behind[1], behind[2]));
        for (i, (h, s)) in holdout.rgba.iter().zip(&solid.rgba).enumerate() {
            assert!((s[3] - 1.0).abs() < 1e-3, "{name}: a solid background is opaque: pixel {i} {s:?}");
            for c in 0..3 {
                let composite = h[c] + (1.0 - h[3]) * behind[c];
                assert!(
                    (composite - s[c]).abs() <= 2e-3 + 2e-3 * s[c].abs(),
                    "{name} pixel {i}: {h:?} over {behind:?} is {composite}, the render {s:?}"
                );
            }
        }
    }
    // Alpha is the coverage: nothing in the corners (colour premultiplied: black), the
    // opaque triangle covered, the blended one alone 0.4, where it is over the opaque one 1.
    let a = |x: usize, y: usize| holdout.rgba[y * holdout.width + x];
    assert_eq!(a(0, 0), [0.0; 4]);
    let alphas: Vec<f32> = holdout.rgba.iter().map(|p| p[3]).collect();
    let near = |v: f32| alphas.iter().filter(|a| (**a - v).abs() < 0.01).count();
    assert!(near(0.4) > 10 && near(1.0) > 10 && near(0.0) > 100, "0.4: {}, 1: {}, 0: {}", near(0.4), near(1.0), near(0.0));
    // The default and the environment draw it: opaque everywhere.
    assert!(render("env", "env").rgba.iter().all(|p| (p[3] - 1.0).abs() < 1e-3));
    let asset_arg = asset.to_str().unwrap();
    expect_usage(&[asset_arg, "--background", "1,0"], "is not backdrop, env, transparent or R,G,B");
    expect_usage(&[asset_arg, "--background", "1,-1,0"], "is not backdrop, env, transparent or R,G,B");
}

#[test]
fn a_solid_background_is_written_as_given_whatever_the_exposure() {
    let dir = tempfile::tempdir().unwrap();
    let asset = write_two_triangles(dir.path());
    let out = dir.path().join("out");
    let o = render_tiny(&asset, &out, &["--background", "0.25,0.5,1", "--exposure", "2"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let f = read_exr(&out.join(frame_name(0)));
    assert_eq!(f.rgba[0], [0.25, 0.5, 1.0, 1.0]);
    // The lit triangle is scaled by 2^2 against a render at exposure 0.
    let o = render_tiny(&asset, &dir.path().join("ev0"), &["--background", "0.25,0.5,1"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let ev0 = read_exr(&dir.path().join("ev0").join(frame_name(0)));
    let c = (f.height / 2) * f.width + f.width / 2;
    for k in 0..3 {
        assert!(
            (f.rgba[c][k] - 4.0 * ev0.rgba[c][k]).abs() <= 1e-2 * f.rgba[c][k].max(1e-3),
            "{:?} {:?}",
            f.rgba[c],
            ev0.rgba[c]
        );
    }
}

#[test]
fn ortho_frames_the_bounds_from_an_axis_and_frames_carry_their_view() {
    let dir = tempfile::tempdir().unwrap();
    // The triangle spans x and y from -1 to 1 in the plane z = 0: from +Z it fills the
    // frame to its edges; from +X it is edge-on (a line at most).
    let asset = write_triangle(dir.path(), "tri", &POSITIONS, |_| {});
    let render = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let o = lacquer()
            .arg("render")
            .arg(&asset)
            .args(["--turntable", "3", "--frames", "2", "--size", "32x32", "--background", "transparent", "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{extra:?}: {}", text(&o));
        out.join(frame_name(2))
    };
    let front = read_exr(&render("front", &["--ortho", "+Z"]));
    let a = |f: &Frame, x: usize, y: usize| f.rgba[y * f.width + x][3];
    // The bottom corners and the apex touch the frame's edges; the top corners are empty.
    assert!(a(&front, 0, 31) > 0.2 && a(&front, 31, 31) > 0.2 && a(&front, 16, 0) > 0.2, "{:?}", front.rgba[31 * 32]);
    assert_eq!(a(&front, 0, 0), 0.0);
    assert_eq!(a(&front, 31, 0), 0.0);
    // Orthographic: the covered area is half the frame (a perspective view would not fill it so).
    let covered: f32 = front.rgba.iter().map(|p| p[3]).sum::<f32>() / (32.0 * 32.0);
    assert!((covered - 0.5).abs() < 0.03, "{covered}");
    let side = read_exr(&render("side", &["--ortho", "+X"]));
    let covered: f32 = side.rgba.iter().map(|p| p[3]).sum::<f32>() / (32.0 * 32.0);
    assert!(covered < 0.1, "edge-on: {covered}");

    // The header: worldToCamera and worldToNDC (OpenEXR's standard names, m44f), the
    // frame number, the asset and the software.
    let path = render("header", &["--ortho", "-Z"]);
    let meta = exr::meta::MetaData::read_from_file(&path, false).unwrap();
    let h = &meta.headers[0].own_attributes;
    let ndc = h.world_to_normalized_device.expect("worldToNDC");
    // Imath: p' = p M. From -Z (upside down, as USD's card), the corner (1, -1, 0) is at the
    // right edge, at the top.
    let p = [1.0f32, -1.0, 0.0];
    let x = p[0] * ndc[0] + p[1] * ndc[4] + p[2] * ndc[8] + ndc[12];
    let w = p[0] * ndc[3] + p[1] * ndc[7] + p[2] * ndc[11] + ndc[15];
    let y = p[0] * ndc[1] + p[1] * ndc[5] + p[2] * ndc[9] + ndc[13];
    assert!((x / w - 1.0).abs() < 1e-4 && (y / w - 1.0).abs() < 1e-4, "{x} {y} / {w}");
    assert!(h.world_to_camera.is_some());
    use exr::meta::attribute::{AttributeValue, Text};
    assert!(matches!(h.other.get(&Text::from("frame")), Some(AttributeValue::I32(2))), "{:?}", h.other);
    assert!(
        matches!(h.other.get(&Text::from("asset")), Some(AttributeValue::Text(t)) if t.to_string().ends_with("tri.gltf")),
        "{:?}",
        h.other
    );
    assert!(h.software_name.as_ref().is_some_and(|s| s.to_string().starts_with("Lacquer ")));

    let asset_arg = asset.to_str().unwrap();
    expect_usage(&[asset_arg, "--ortho", "X"], "axis \"X\" is not one of +X -X +Y -Y +Z -Z");
    expect_usage(&[asset_arg, "--ortho", "+Y", "--fov", "30"], "--fov and --ortho are two different shots");
    expect_usage(&[asset_arg, "--ortho", "+Y", "--camera", "first"], "--camera and --ortho are two different shots");
}

/// `--no-shadows` draws no shadow map (no `shadow` pass among those `render` prints) and
/// changes the frame of a sample whose spheres shadow the floor; `--reference` refuses it.
#[test]
fn no_shadows_draws_no_shadow_pass_and_lights_what_was_in_shadow() {
    let dir = tempfile::tempdir().unwrap();
    let render = |extra: &[&str], name: &str| {
        let out = dir.path().join(name);
        let o = lacquer()
            .args(["render", "samples/ext_ior.glb", "--size", "64x64", "--frames", "0-0", "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        (stderr(&o), read_exr(&out.join("frame_0000.exr")))
    };
    let (with_log, with) = render(&[], "with");
    let (without_log, without) = render(&["--no-shadows"], "without");
    // Pass times are printed where the device has timestamp queries (lavapipe has).
    if with_log.contains("render pass main") {
        assert!(with_log.contains("render pass shadow"), "{with_log}");
        assert!(!without_log.contains("render pass shadow"), "{without_log}");
    }
    let sum = |f: &Frame| f.rgba.iter().map(|p| p[0] + p[1] + p[2]).sum::<f32>();
    assert!(sum(&without) > sum(&with) * 1.001, "unshadowed {} against shadowed {}", sum(&without), sum(&with));
    let o = lacquer()
        .args(["render", "samples/ext_ior.glb", "--reference", "--no-shadows", "--size", "8x8", "--out"])
        .arg(dir.path().join("ref"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(64), "{}", text(&o));
    assert!(stderr(&o).contains("--no-shadows"), "{}", text(&o));
}
