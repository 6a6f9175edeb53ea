//! A 1M-triangle USD mesh: lacquer's import against usd-core alone.
//!
//! `cargo bench -p lacquer-importer --bench usd_import` writes a .usdc grid of 501,264
//! quads (1,002,528 triangles) with the venv's usd-core, then measures, each as the median
//! of RUNS:
//! - usd-core alone: a fresh Python process that imports pxr, opens the stage and reads
//!   points, faceVertexCounts, faceVertexIndices, normals and st into memory (whole
//!   process, from spawn to exit; the time inside Python from before `import pxr` is
//!   printed too);
//! - lacquer: `lacquer_importer::load` in this process with a cold bridge (the bridge
//!   process started, the stage opened, the arrays sent, triangulated and mapped), and
//!   with the bridge already running (a batch's second asset).
//!
//! Two variants: every primvar per vertex (one vertex per point), and st faceVarying
//! and indexed (one vertex per face corner, the common DCC export).

use std::path::Path;
use std::process::Command;
use std::time::Instant;

const RUNS: usize = 7;
const N: usize = 708; // quads per side: 708 * 708 * 2 = 1,002,528 triangles

const WRITE: &str = r#"
import sys
from pxr import Usd, UsdGeom, Vt, Sdf, Gf
path, n, fv = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "fv"
stage = Usd.Stage.CreateNew(path)
UsdGeom.SetStageMetersPerUnit(stage, 1.0)
m = UsdGeom.Mesh.Define(stage, "/grid")
v = n + 1
pts = Vt.Vec3fArray([Gf.Vec3f(i / n, j / n, 0.0) for j in range(v) for i in range(v)])
idx = []
for j in range(n):
    for i in range(n):
        a = j * v + i
        idx += [a, a + 1, a + v + 1, a + v]
m.GetPointsAttr().Set(pts)
m.GetFaceVertexCountsAttr().Set(Vt.IntArray([4] * (n * n)))
m.GetFaceVertexIndicesAttr().Set(Vt.IntArray(idx))
m.GetNormalsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(0, 0, 1)] * (v * v)))
m.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
pv = UsdGeom.PrimvarsAPI(m).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
        UsdGeom.Tokens.faceVarying if fv else UsdGeom.Tokens.vertex)
pv.Set(Vt.Vec2fArray([Gf.Vec2f(p[0], p[1]) for p in pts]))
if fv:
    pv.SetIndices(Vt.IntArray(idx))
stage.GetRootLayer().Save()
"#;

const READ: &str = r#"
import sys, time
t0 = time.perf_counter()
from pxr import Usd, UsdGeom
stage = Usd.Stage.Open(sys.argv[1])
m = UsdGeom.Mesh(stage.GetPrimAtPath("/grid"))
arrays = [m.GetPointsAttr().Get(), m.GetFaceVertexCountsAttr().Get(), m.GetFaceVertexIndicesAttr().Get(),
          m.GetNormalsAttr().Get()]
pv = UsdGeom.PrimvarsAPI(m).GetPrimvar("st")
arrays += [pv.Get(), pv.GetIndices()]
total = sum(len(memoryview(a).cast("B")) for a in arrays if a is not None)
print(time.perf_counter() - t0, total)
"#;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let python = lacquer_importer::usd::client::python_candidates().into_iter().next().unwrap();
    let dir = tempfile::tempdir().unwrap();
    println!("1M-triangle USD import, {RUNS} runs each, medians (python: {})", python.display());
    for fv in [false, true] {
        let name = if fv { "st faceVarying indexed" } else { "all per vertex" };
        let path = dir.path().join(if fv { "grid_fv.usdc" } else { "grid.usdc" });
        let ok = Command::new(&python)
            .args(["-c", WRITE])
            .arg(&path)
            .arg(N.to_string())
            .arg(if fv { "fv" } else { "v" })
            .status()
            .unwrap();
        assert!(ok.success(), "writing the stage");

        // Interleaved, so that both sides see the same machine.
        let (mut usd_proc, mut usd_inside, mut cold, mut warm) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut tris = 0;
        for _ in 0..RUNS {
            let t = Instant::now();
            let out = Command::new(&python).args(["-c", READ]).arg(&path).output().unwrap();
            usd_proc.push(t.elapsed().as_secs_f64());
            let text = String::from_utf8_lossy(&out.stdout);
            usd_inside.push(text.split_whitespace().next().and_then(|s| s.parse().ok()).expect("python's timing"));

            lacquer_importer::usd::stop_bridge();
            let t = Instant::now();
            let s = lacquer_importer::load(Path::new(&path), &Default::default()).unwrap();
            cold.push(t.elapsed().as_secs_f64());
            tris = s.meshes.iter().map(|m| m.indices.len() / 3).sum::<usize>();
            drop(s);
            let t = Instant::now();
            let s = lacquer_importer::load(Path::new(&path), &Default::default()).unwrap();
            warm.push(t.elapsed().as_secs_f64());
            drop(s);
        }
        assert_eq!(tris, N * N * 2);
        let (up, ui, c, w) = (median(usd_proc), median(usd_inside), median(cold), median(warm));
        println!("{name}: {tris} triangles");
        println!("  usd-core alone, whole process      {up:.3} s  (inside Python, import pxr to arrays read: {ui:.3} s)");
        println!("  lacquer load, cold bridge          {c:.3} s  = {:.2}x usd-core's whole process", c / up);
        println!("  lacquer load, bridge running       {w:.3} s  = {:.2}x usd-core inside Python", w / ui);
    }
}
