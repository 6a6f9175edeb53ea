//! MaterialX import: a generated scene of 100 .mtlx materials, and the bridge's start on a
//! stage without MaterialX beside the same stage naming one document.
//!
//! `cargo bench -p lacquer-importer --bench mtlx_import` writes, in a temporary folder,
//! 100 MaterialX documents (a Standard Surface each, every other one fed by a node graph:
//! a tiled image times a constant colour, a normal map, a folded constant roughness) and
//! a .usda with 100 quads, each referencing and binding one document's material. Then, as
//! medians of RUNS interleaved runs, `lacquer_importer::load`:
//! - the 100-material scene with a cold bridge (process started, MaterialX imported and its
//!   library loaded, 100 documents translated, the stage composed and mapped) and with the
//!   bridge running;
//! - one quad without MaterialX, and the same quad bound to one .mtlx material, each with
//!   a cold bridge: what loading MaterialX only when a .mtlx is met saves.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

const RUNS: usize = 7;
const MATERIALS: usize = 100;

fn document(i: usize) -> String {
    let c = [(i % 10) as f32 / 10.0, ((i / 10) % 10) as f32 / 10.0, 0.5];
    let graph = i % 2 == 1;
    let mut s = String::from("<?xml version=\"1.0\"?>\n<materialx version=\"1.39\" colorspace=\"lin_rec709\">\n");
    if graph {
        write!(
            s,
            r#"  <nodegraph name="NG">
    <tiledimage name="paint" type="color3"><input name="file" type="filename" value="paint.png" colorspace="srgb_texture" /><input name="uvtiling" type="vector2" value="2, 2" /></tiledimage>
    <multiply name="tint" type="color3"><input name="in1" type="color3" nodename="paint" /><input name="in2" type="color3" value="{}, {}, {}" /></multiply>
    <image name="bump" type="vector3"><input name="file" type="filename" value="normal.png" /></image>
    <normalmap name="nmap" type="vector3"><input name="in" type="vector3" nodename="bump" /></normalmap>
    <constant name="r" type="float"><input name="value" type="float" value="0.6" /></constant>
    <multiply name="rough" type="float"><input name="in1" type="float" nodename="r" /><input name="in2" type="float" value="0.5" /></multiply>
    <output name="color" type="color3" nodename="tint" /><output name="normal" type="vector3" nodename="nmap" /><output name="rough" type="float" nodename="rough" />
  </nodegraph>
  <standard_surface name="SR" type="surfaceshader">
    <input name="base_color" type="color3" nodegraph="NG" output="color" />
    <input name="normal" type="vector3" nodegraph="NG" output="normal" />
    <input name="specular_roughness" type="float" nodegraph="NG" output="rough" />
    <input name="metalness" type="float" value="0.5" />
  </standard_surface>
"#,
            c[0], c[1], c[2]
        )
        .unwrap();
    } else {
        write!(
            s,
            r#"  <standard_surface name="SR" type="surfaceshader">
    <input name="base_color" type="color3" value="{}, {}, {}" />
    <input name="specular_roughness" type="float" value="0.3" />
    <input name="coat" type="float" value="0.5" />
  </standard_surface>
"#,
            c[0], c[1], c[2]
        )
        .unwrap();
    }
    writeln!(s, "  <surfacematerial name=\"m{i}\" type=\"material\"><input name=\"surfaceshader\" type=\"surfaceshader\" nodename=\"SR\" /></surfacematerial>\n</materialx>").unwrap();
    s
}

fn quad(name: &str, x: usize, binding: Option<&str>) -> String {
    let (a, b) = (x as f32 * 2.0, x as f32 * 2.0 + 1.0);
    let api = if binding.is_some() { " ( prepend apiSchemas = [\"MaterialBindingAPI\"] )" } else { "" };
    let rel = binding.map(|m| format!("    rel material:binding = <{m}>\n")).unwrap_or_default();
    format!(
        "def Mesh \"{name}\"{api} {{\n    int[] faceVertexCounts = [4]\n    int[] faceVertexIndices = [0, 1, 2, 3]\n    point3f[] points = [({a}, 0, 0), ({b}, 0, 0), ({b}, 1, 0), ({a}, 1, 0)]\n    texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = \"vertex\")\n{rel}}}\n"
    )
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn png(path: &Path, rgb: [u8; 3]) {
    let img = image::RgbImage::from_pixel(8, 8, image::Rgb(rgb));
    img.save(path).unwrap();
}

fn main() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    png(&d.join("paint.png"), [200, 100, 50]);
    png(&d.join("normal.png"), [128, 128, 255]);
    let mut scene = String::from("#usda 1.0\n(\n    metersPerUnit = 1\n)\n");
    for i in 0..MATERIALS {
        std::fs::write(d.join(format!("m{i}.mtlx")), document(i)).unwrap();
        writeln!(scene, "def Scope \"X{i}\" ( references = @./m{i}.mtlx@</MaterialX> ) {{}}").unwrap();
    }
    for i in 0..MATERIALS {
        scene += &quad(&format!("q{i}"), i, Some(&format!("/X{i}/Materials/m{i}")));
    }
    let many = d.join("materials100.usda");
    std::fs::write(&many, scene).unwrap();
    let plain = d.join("plain.usda");
    std::fs::write(&plain, format!("#usda 1.0\n{}", quad("q", 0, None))).unwrap();
    let one = d.join("one_mtlx.usda");
    std::fs::write(
        &one,
        format!(
            "#usda 1.0\ndef Scope \"X\" ( references = @./m1.mtlx@</MaterialX> ) {{}}\n{}",
            quad("q", 0, Some("/X/Materials/m1"))
        ),
    )
    .unwrap();

    let load = |p: &Path| {
        let s = lacquer_importer::load(p, &Default::default()).unwrap_or_else(|e| panic!("{e}"));
        assert!(s.meshes.iter().all(|m| m.material.is_some()) || p == plain, "every quad bound: {:#?}", s.diagnostics);
        s
    };
    let (mut cold, mut warm, mut plain_cold, mut one_cold) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..RUNS {
        lacquer_importer::usd::stop_bridge();
        let t = Instant::now();
        let s = load(&many);
        cold.push(t.elapsed().as_secs_f64());
        assert_eq!(s.materials.len(), MATERIALS);
        let t = Instant::now();
        load(&many);
        warm.push(t.elapsed().as_secs_f64());

        lacquer_importer::usd::stop_bridge();
        let t = Instant::now();
        load(&plain);
        plain_cold.push(t.elapsed().as_secs_f64());
        lacquer_importer::usd::stop_bridge();
        let t = Instant::now();
        load(&one);
        one_cold.push(t.elapsed().as_secs_f64());
    }
    println!("MaterialX import, {RUNS} runs each, medians");
    println!("  {MATERIALS} .mtlx materials on {MATERIALS} quads, cold bridge   {:.3} s", median(cold));
    println!("  {MATERIALS} .mtlx materials on {MATERIALS} quads, bridge running {:.3} s", median(warm));
    println!("  one quad, no MaterialX, cold bridge            {:.3} s", median(plain_cold));
    println!("  one quad bound to one .mtlx, cold bridge       {:.3} s", median(one_cold));
}
