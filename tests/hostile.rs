//! A hostile corpus, generated here: headers that claim huge images (PNG, JPEG, EXR, HDR),
//! accessors that claim billions of elements, a GLB whose lengths lie, a deep node chain that
//! loops, a FIFO and devices as buffers, links, absolute and percent-encoded paths out of the
//! folder, USD composition (references, payloads, sublayers, a dome light's texture)
//! reaching outside it. Every case is rendered: it must fail cleanly (exit 3, the file
//! named), within a time bound, with nothing written, nothing left in its TMPDIR and no
//! process of it left running, and no child may have used 1 GiB. The bridge's own faults
//! (a hang, garbage or TF_DEBUG output on stdout, a death mid-request, a `json.py` in the
//! working directory) are `tests/usd_bridge.rs`; a frame past the GPU timeout is below.

mod common;
mod corpus;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::*;
use serde_json::{json, Value};

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

/// A PNG of a signature, an IHDR claiming `w` x `h` RGBA pixels (valid CRCs), a scrap of
/// IDAT and IEND: a zip bomb's header.
fn png_header(w: u32, h: u32) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8], data: &[u8]| {
        out.extend((data.len() as u32).to_be_bytes());
        let body: Vec<u8> = kind.iter().chain(data).copied().collect();
        out.extend(&body);
        out.extend(crc32(&body).to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 6, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    // A few bytes of deflate that would have to inflate to the whole image.
    chunk(b"IDAT", &[0x78, 0x9c, 0x63, 0x60, 0x18, 0x05, 0xa3, 0x60, 0x14, 0x0c, 0x77, 0x00, 0x00]);
    chunk(b"IEND", &[]);
    out
}

/// A baseline JPEG whose frame header claims `w` x `h` pixels, and nothing else.
fn jpeg_header(w: u16, h: u16) -> Vec<u8> {
    let mut out = vec![0xFF, 0xD8, 0xFF, 0xC0, 0, 17, 8];
    out.extend(h.to_be_bytes());
    out.extend(w.to_be_bytes());
    out.extend([3, 1, 0x11, 0, 2, 0x11, 0, 3, 0x11, 0]);
    out.extend([0xFF, 0xD9]);
    out
}

/// A Radiance HDR whose resolution line claims `w` x `h` pixels, and one scanline's scrap.
fn hdr_header(w: u32, h: u32) -> Vec<u8> {
    let mut out = format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n").into_bytes();
    out.extend([2, 2, 0, 0]);
    out
}

/// A USD stage of one triangle under `/W`.
const USD_MESH: &str = "def Xform \"W\" {\n    def Mesh \"a\" {\n        int[] faceVertexCounts = [3]\n        int[] faceVertexIndices = [0, 1, 2]\n        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n    }\n}\n";

/// The corpus triangle with a base colour image at `uri`.
fn textured(uri: &str) -> Value {
    let mut g = corpus::triangle(Some("t.bin"));
    g["images"] = json!([{ "uri": uri }]);
    g["textures"] = json!([{ "source": 0 }]);
    g["materials"] = json!([{ "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 } } }]);
    g["meshes"][0]["primitives"][0]["material"] = json!(0);
    g
}

struct Case {
    asset: PathBuf,
    extra: Vec<String>,
    expect: &'static str,
    /// The file the message must name (the asset, or the environment).
    names: PathBuf,
}

fn write_corpus(dir: &Path) -> Vec<(&'static str, Case)> {
    let bin = corpus::triangle_bin();
    std::fs::write(dir.join("t.bin"), &bin).unwrap();
    let gltf = |name: &str, doc: Value| {
        let p = dir.join(format!("{name}.gltf"));
        std::fs::write(&p, serde_json::to_vec(&doc).unwrap()).unwrap();
        p
    };
    let case = |asset: PathBuf, expect: &'static str| Case { names: asset.clone(), asset, extra: Vec::new(), expect };
    let mut cases = Vec::new();

    std::fs::write(dir.join("wide.png"), png_header(100_000, 100_000)).unwrap();
    cases.push(("png 100000x100000", case(gltf("png_wide", textured("wide.png")), "over the limit of 16384 on a side")));
    std::fs::write(dir.join("bomb.png"), png_header(16384, 16384)).unwrap();
    cases.push(("png 16384x16384", case(gltf("png_bomb", textured("bomb.png")), "over the limit of 67108864 pixels")));
    std::fs::write(dir.join("wide.jpg"), jpeg_header(65000, 65000)).unwrap();
    cases.push(("jpeg 65000x65000", case(gltf("jpeg_wide", textured("wide.jpg")), "wide.jpg")));

    let mut huge = corpus::triangle(Some("t.bin"));
    huge["accessors"][0]["count"] = json!(1u64 << 31);
    cases.push(("accessor of 2^31 elements", case(gltf("accessor_huge", huge), "--max-accessor-elements")));
    let mut buffer = corpus::triangle(Some("t.bin"));
    buffer["buffers"][0]["byteLength"] = json!(1u64 << 40);
    cases.push(("buffer of 2^40 bytes", case(gltf("buffer_huge", buffer), "--max-buffer-bytes")));

    // A chain of 100,000 nodes whose last child is the first: a loop.
    let n = 100_000;
    let mut chain = corpus::triangle(Some("t.bin"));
    let mut nodes: Vec<Value> = (0..n).map(|i| json!({ "children": [(i + 1) % n] })).collect();
    nodes[0]["mesh"] = json!(0);
    chain["nodes"] = json!(nodes);
    cases.push(("node chain looping after 100000", case(gltf("chain_loop", chain), "NODE_LOOP")));

    // GLBs whose lengths lie: the JSON chunk's, and the header's total.
    let glb = corpus::glb(&corpus::triangle(None), &bin);
    let mut chunk = glb.clone();
    chunk[12..16].copy_from_slice(&(u32::MAX - 3).to_le_bytes());
    std::fs::write(dir.join("chunk_lies.glb"), chunk).unwrap();
    cases.push(("GLB JSON chunk length 4 GiB", case(dir.join("chunk_lies.glb"), "broken GLB")));
    let mut total = glb;
    total[8..12].copy_from_slice(&u32::MAX.to_le_bytes());
    std::fs::write(dir.join("total_lies.glb"), total).unwrap();
    cases.push(("GLB total length 4 GiB", case(dir.join("total_lies.glb"), "broken GLB")));

    #[cfg(unix)]
    {
        let fifo = dir.join("fifo.bin");
        let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        cases.push(("FIFO as a buffer", case(gltf("fifo", corpus::triangle(Some("fifo.bin"))), "which is a FIFO")));
        std::os::unix::fs::symlink("/etc/hostname", dir.join("link.png")).unwrap();
        cases.push(("link to /etc/hostname", case(gltf("link", textured("link.png")), "outside the asset's folder")));
    }
    cases.push(("absolute path", case(gltf("absolute", textured("/etc/hostname")), "outside the asset's folder")));
    cases.push(("encoded ..", case(gltf("encoded", textured("%2E%2E/%2E%2E/etc/hostname")), "refused")));

    std::fs::write(dir.join("wide.hdr"), hdr_header(100_000, 100_000)).unwrap();
    cases.push((
        "hdr texture 100000x100000",
        case(gltf("hdr_wide", textured("wide.hdr")), "over the limit of 16384 on a side"),
    ));
    let mut env = case(gltf("plain_hdr", corpus::triangle(Some("t.bin"))), "over the limit of 16384 on a side");
    env.extra = vec!["--env".into(), dir.join("wide.hdr").display().to_string()];
    env.names = dir.join("wide.hdr");
    cases.push(("hdr environment 100000x100000", env));

    // Devices as buffers and images, where a root allows their folder: still not regular files.
    #[cfg(unix)]
    for (name, doc) in [("dev_zero", corpus::triangle(Some("/dev/zero"))), ("dev_urandom", textured("/dev/urandom"))] {
        let mut c = case(gltf(name, doc), "which is a device, not a regular file");
        c.extra = vec!["--allow-root".into(), "/dev".into()];
        cases.push((name, c));
    }
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink("/dev/zero", dir.join("zero.bin")).unwrap();
        let mut c = case(gltf("dev_link", corpus::triangle(Some("zero.bin"))), "which is a device, not a regular file");
        c.extra = vec!["--allow-root".into(), "/dev".into()];
        cases.push(("link to /dev/zero", c));
    }

    // USD composition reaching out of the asset's folder (`asset/`): a reference, a payload,
    // a sublayer through a link, a dome light's texture.
    let sub = dir.join("asset");
    std::fs::create_dir(&sub).unwrap();
    std::fs::write(dir.join("outside.usda"), format!("#usda 1.0\n(\n    defaultPrim = \"W\"\n)\n{USD_MESH}")).unwrap();
    std::fs::copy(root().join("importer/tests/data/fuzz/exr-data-window-2097152-wide.exr"), dir.join("outside.exr")).unwrap();
    let usd = |name: &str, text: String| {
        let p = sub.join(format!("{name}.usda"));
        std::fs::write(&p, text).unwrap();
        p
    };
    let outside = "outside the asset's folder and every allowed root";
    let arc = |kind: &str| format!("#usda 1.0\ndef Xform \"X\" (\n    prepend {kind} = @../outside.usda@\n)\n{{\n}}\n");
    cases.push(("USD reference outside", case(usd("reference", arc("references")), outside)));
    cases.push(("USD payload outside", case(usd("payload", arc("payload")), outside)));
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(dir.join("outside.usda"), sub.join("link.usda")).unwrap();
        cases.push((
            "USD sublayer through a link",
            case(usd("sublayer", format!("#usda 1.0\n(\n    subLayers = [@./link.usda@]\n)\n{USD_MESH}")), outside),
        ));
    }
    cases.push((
        "USD dome texture outside",
        case(
            usd(
                "dome",
                format!(
                    "#usda 1.0\n{USD_MESH}def DomeLight \"Sky\" {{\n    asset inputs:texture:file = @../outside.exr@\n}}\n"
                ),
            ),
            outside,
        ),
    ));

    // An EXR environment whose header claims 2097152 x 128 pixels.
    let exr = root().join("importer/tests/data/fuzz/exr-data-window-2097152-wide.exr");
    let mut env = case(gltf("plain", corpus::triangle(Some("t.bin"))), "2097152x128 pixels");
    env.extra = vec!["--env".into(), exr.display().to_string()];
    env.names = exr;
    cases.push(("EXR environment 2097152x128", env));
    cases
}

/// Processes whose command line names `marker` (the bridge's script lives in its TMPDIR).
#[cfg(target_os = "linux")]
fn running_with(marker: &Path) -> Vec<String> {
    let marker = marker.display().to_string();
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        if let Ok(cmdline) = std::fs::read(e.path().join("cmdline")) {
            let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            if e.file_name().to_string_lossy().parse::<u32>().is_ok() && cmdline.contains(&marker) {
                out.push(cmdline);
            }
        }
    }
    out
}

/// The largest resident set of any child this process waited for, in bytes.
#[cfg(unix)]
fn children_peak_bytes() -> u64 {
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    assert_eq!(unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) }, 0);
    usage.ru_maxrss as u64 * 1024
}

#[test]
fn every_hostile_asset_fails_cleanly_in_seconds_with_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let cases = write_corpus(dir.path());
    let tmp = dir.path().join("tmp");
    for (name, case) in &cases {
        let out = dir.path().join("out");
        std::fs::create_dir_all(&tmp).unwrap();
        let t = Instant::now();
        let o = lacquer()
            .env("TMPDIR", &tmp)
            .arg("render")
            .arg(&case.asset)
            .args(["--turntable", "1", "--size", "16x16", "--out"])
            .arg(&out)
            .args(&case.extra)
            .output()
            .unwrap();
        let took = t.elapsed();
        assert!(took < Duration::from_secs(30), "{name}: {took:?}");
        assert_eq!(o.status.code(), Some(3), "{name}: {}", text(&o));
        let err = stderr(&o);
        assert!(err.contains(&case.names.display().to_string()), "{name}: the message does not name the file: {err}");
        assert!(err.contains(case.expect), "{name}: no `{}` in {err}", case.expect);
        assert!(entries(&out).is_empty(), "{name}: {:?}", entries(&out));
        assert!(entries(&tmp).is_empty(), "{name}: left in TMPDIR: {:?}", entries(&tmp));
        #[cfg(target_os = "linux")]
        assert!(running_with(&tmp).is_empty(), "{name}: still running: {:?}", running_with(&tmp));
    }
    #[cfg(unix)]
    {
        let peak = children_peak_bytes();
        assert!(peak < 1 << 30, "a child peaked at {peak} bytes");
    }
    assert!(cases.len() >= 22, "{}", cases.len());
}

/// A device that does not finish a frame in time: a read-back timeout far under what the
/// frame takes (a 2048x2048 frame, the environment's precomputation before it, on any
/// device this runs on) takes the same path as a hung GPU. Exit 4, the message naming the
/// asset and the flag, nothing written; and the process ends in seconds.
#[test]
fn a_frame_past_the_gpu_timeout_is_exit_4_with_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let asset = root().join("samples/metal_rough_grid.glb");
    let t = Instant::now();
    let o = lacquer()
        .arg("render")
        .arg(&asset)
        .args(["--turntable", "1", "--size", "2048x2048", "--gpu-timeout", "0.001", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(t.elapsed() < Duration::from_secs(60), "{:?}", t.elapsed());
    assert_eq!(o.status.code(), Some(4), "{}", text(&o));
    let err = stderr(&o);
    assert!(err.contains(&asset.display().to_string()), "{err}");
    assert!(
        err.contains("the GPU did not finish the frame within 0.001 s (--gpu-timeout raises it); the device may be hung"),
        "{err}"
    );
    assert!(entries(&out).is_empty(), "{:?}", entries(&out));

    // The same frame with the default timeout renders: the timeout, not the frame, failed.
    let o = lacquer()
        .arg("render")
        .arg(&asset)
        .args(["--turntable", "1", "--size", "2048x2048", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(entries(&out), [frame_name(0)].into_iter().collect());

    for bad in ["0", "-1", "nan", "1e9"] {
        let o = lacquer().args(["render", "--gpu-timeout", bad]).arg(&asset).arg("--out").arg(&out).output().unwrap();
        assert_eq!(o.status.code(), Some(64), "--gpu-timeout {bad}: {}", text(&o));
    }
}

/// Ctrl-C during a render: SIGINT sent while a frame is being written (its
/// `.frame_NNNN.exr.PID.tmp` exists) after the first frame is complete. The process exits
/// 130 within seconds, leaves no temporary file in the output folder or the pipeline cache's,
/// and every frame left under its final name is whole (it decodes, at the full size).
#[cfg(unix)]
#[test]
fn an_interrupted_render_leaves_no_temporary_file_and_only_whole_frames() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let cache = dir.path().join("cache");
    let mut child = lacquer()
        .env("LACQUER_CACHE_DIR", &cache)
        .arg("render")
        .arg(root().join("samples/metal_rough_grid.glb"))
        .args(["--turntable", "64", "--size", "1024x1024", "--aov", "normal", "--aov", "depth", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let is_tmp = |n: &String| n.ends_with(".tmp");
    let start = Instant::now();
    // Polled as fast as the folder can be listed: a frame takes tens of milliseconds to write.
    let caught = loop {
        let names = entries(&out);
        if names.contains(&frame_name(0)) && names.iter().any(is_tmp) {
            break names;
        }
        assert!(start.elapsed() < Duration::from_secs(300), "no frame was being written after the first: {names:?}");
        assert!(child.try_wait().unwrap().is_none(), "the render ended before it was interrupted");
        std::thread::sleep(Duration::from_micros(200));
    };
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    let signalled = Instant::now();
    let status = child.wait().unwrap();
    let took = signalled.elapsed();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(took < Duration::from_secs(10), "{took:?}");
    let left = entries(&out);
    assert!(!left.iter().any(is_tmp), "interrupted while {caught:?} existed, left {left:?}");
    let pipelines = entries(&cache.join("pipelines"));
    assert!(!pipelines.iter().any(is_tmp), "{pipelines:?}");
    assert!(!left.is_empty());
    for name in &left {
        let frame = lacquer_importer::decode_exr(&std::fs::read(out.join(name)).unwrap())
            .unwrap_or_else(|e| panic!("{name} is not a whole frame: {e}"));
        assert_eq!((frame.width, frame.height), (1024, 1024), "{name}");
    }
}
