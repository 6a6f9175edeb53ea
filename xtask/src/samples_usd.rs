//! Each sample also as USD: the glTF sample imported into the model, then written as a
//! `.usda` whose materials use the project's layered schema (schemas/usd/, one
//! `LacquerLayerAPI` instance per layer, every value exact) and whose textures are PNGs
//! beside it. Meshes are instanceable prototypes (one per glTF primitive), so the USD
//! importer's scene-graph instancing is exercised too. Deterministic: the same scene gives
//! the same bytes.

use std::fmt::Write as _;

use lacquer_schema::{
    AlphaMode, ColorSpace, Light, LightKind, Material, Param, Scene, TextureBinding, TransmissionPath, Wrap,
};

use crate::Error;

/// A file of a USD sample: its name relative to the samples folder, and its bytes.
pub type File = (String, Vec<u8>);

fn f(x: f32) -> String {
    // Rust's shortest round-trip form; USD reads it back to the same f32.
    let s = format!("{x:?}");
    s.trim_end_matches(".0").to_string()
}

fn v3(v: [f32; 3]) -> String {
    format!("({}, {}, {})", f(v[0]), f(v[1]), f(v[2]))
}

fn wrap_token(w: Wrap) -> &'static str {
    match w {
        Wrap::Repeat => "repeat",
        Wrap::MirroredRepeat => "mirror",
        Wrap::ClampToEdge => "clamp",
    }
}

struct Writer<'a> {
    scene: &'a Scene,
    /// Texture index -> its PNG's name.
    png_names: Vec<String>,
    /// Material index -> its prim's name (the material's name as an identifier).
    mat_names: Vec<String>,
    out: String,
}

impl Writer<'_> {
    /// A UsdUVTexture (with its reader and transform) under `mat`, returning the
    /// connection path of the output the binding reads.
    fn texture<T>(&mut self, mat: &str, node: &str, b: &TextureBinding<T>, scale: [f32; 4], bias: [f32; 4]) -> String {
        let t = &self.scene.textures[b.texture];
        let cs = match t.info.color_space {
            ColorSpace::Srgb => "sRGB",
            // Imported texels are linear Rec.709 whatever the source's space (glTF has two).
            _ => "raw",
        };
        let reader = format!("{mat}/{node}_st");
        let o = &mut self.out;
        let _ = writeln!(o, "        def Shader \"{node}\" {{");
        let _ = writeln!(o, "            uniform token info:id = \"UsdUVTexture\"");
        let _ = writeln!(o, "            asset inputs:file = @{}@", self.png_names[b.texture]);
        let _ = writeln!(o, "            token inputs:sourceColorSpace = \"{cs}\"");
        let _ = writeln!(o, "            token inputs:wrapS = \"{}\"", wrap_token(t.info.sampler.wrap_s));
        let _ = writeln!(o, "            token inputs:wrapT = \"{}\"", wrap_token(t.info.sampler.wrap_t));
        let _ = writeln!(
            o,
            "            float4 inputs:scale = ({}, {}, {}, {})",
            f(scale[0]),
            f(scale[1]),
            f(scale[2]),
            f(scale[3])
        );
        if bias != [0.0; 4] {
            let _ = writeln!(
                o,
                "            float4 inputs:bias = ({}, {}, {}, {})",
                f(bias[0]),
                f(bias[1]),
                f(bias[2]),
                f(bias[3])
            );
        }
        let st_source = match b.uv_transform {
            Some(_) => format!("{mat}/{node}_xf.outputs:result"),
            None => format!("{reader}.outputs:result"),
        };
        let _ = writeln!(o, "            float2 inputs:st.connect = <{st_source}>");
        let _ = writeln!(o, "            float outputs:r\n            float outputs:g\n            float outputs:b\n            float outputs:a\n            float2 outputs:rg\n            float3 outputs:rgb");
        let _ = writeln!(o, "        }}");
        let _ = writeln!(o, "        def Shader \"{node}_st\" {{");
        let _ = writeln!(o, "            uniform token info:id = \"UsdPrimvarReader_float2\"");
        let _ = writeln!(o, "            string inputs:varname = \"{}\"", if b.uv_set == 0 { "st" } else { "st1" });
        let _ = writeln!(o, "            float2 outputs:result\n        }}");
        if let Some(x) = b.uv_transform {
            // The importer's inverse: glTF uv' = R(-th) S uv + o  <->  USD st' = R(th) S st + t,
            // t = (ox + sy sin th, 1 - oy - sy cos th).
            let th = x.rotation;
            let t = [x.offset[0] + x.scale[1] * th.sin(), 1.0 - x.offset[1] - x.scale[1] * th.cos()];
            let _ = writeln!(o, "        def Shader \"{node}_xf\" {{");
            let _ = writeln!(o, "            uniform token info:id = \"UsdTransform2d\"");
            let _ = writeln!(o, "            float2 inputs:in.connect = <{reader}.outputs:result>");
            let _ = writeln!(o, "            float inputs:rotation = {}", f(th.to_degrees()));
            let _ = writeln!(o, "            float2 inputs:scale = ({}, {})", f(x.scale[0]), f(x.scale[1]));
            let _ = writeln!(o, "            float2 inputs:translation = ({}, {})", f(t[0]), f(t[1]));
            let _ = writeln!(o, "            float2 outputs:result\n        }}");
        }
        format!("{mat}/{node}.outputs:{}", b.channels.swizzle())
    }

    /// Writes `decl name = value` or `decl name.connect = <...>` into `inputs`.
    fn scalar(&mut self, inputs: &mut String, mat: &str, name: &str, p: &Param<f32>) {
        match p {
            Param::Constant(c) => {
                let _ = writeln!(inputs, "            float inputs:{name} = {}", f(*c));
            }
            Param::Texture(b) => {
                let node = format!("T_{}", name.replace(':', "_"));
                let k = b.factor;
                let path = self.texture(mat, &node, b, [k; 4], [0.0; 4]);
                let _ = writeln!(inputs, "            float inputs:{name}.connect = <{path}>");
            }
        }
    }

    fn color(&mut self, inputs: &mut String, mat: &str, name: &str, p: &Param<[f32; 3]>) {
        match p {
            Param::Constant(c) => {
                let _ = writeln!(inputs, "            color3f inputs:{name} = {}", v3(*c));
            }
            Param::Texture(b) => {
                let node = format!("T_{}", name.replace(':', "_"));
                let k = b.factor;
                let path = self.texture(mat, &node, b, [k[0], k[1], k[2], 1.0], [0.0; 4]);
                let _ = writeln!(inputs, "            color3f inputs:{name}.connect = <{path}>");
            }
        }
    }

    fn material(&mut self, i: usize, m: &Material) {
        let mat = format!("/Looks/{}", self.mat_names[i]);
        let shader = format!("{mat}/Layered");
        let mut inputs = String::new();
        let mut schemas = vec!["\"LacquerLayeredAPI\"".to_string()];
        let _ = writeln!(
            self.out,
            "    def Material \"{}\" (\n        displayName = \"{}\"\n    ) {{",
            self.mat_names[i],
            m.name.replace('"', "'")
        );
        let _ = writeln!(self.out, "        token outputs:surface.connect = <{shader}.outputs:surface>");
        for (l, layer) in m.layers.iter().enumerate() {
            // Instance names: the layer's name, made unique and a valid identifier.
            let mut n: String = layer.name.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
            if n.is_empty() || n.starts_with(|c: char| c.is_ascii_digit()) {
                n = format!("layer{n}");
            }
            if m.layers[..l].iter().any(|o| o.name == layer.name) {
                n = format!("{n}{l}");
            }
            schemas.push(format!("\"LacquerLayerAPI:{n}\""));
            let p = |k: &str| format!("layer:{n}:{k}");
            let s = &layer.surface;
            self.scalar(&mut inputs, &mat, &p("roughness"), &s.roughness);
            if let Some(nb) = &s.normal {
                let k = nb.factor;
                let path = self.texture(&mat, &format!("T_{n}_normal"), nb, [2.0 * k, 2.0 * k, 2.0, 1.0], [-k, -k, -1.0, 0.0]);
                let _ = writeln!(inputs, "            normal3f inputs:{}.connect = <{path}>", p("normal"));
            }
            self.scalar(&mut inputs, &mat, &p("anisotropy"), &s.anisotropy.strength);
            let _ = writeln!(inputs, "            float inputs:{} = {}", p("anisotropyRotation"), f(s.anisotropy.rotation));
            if let Some(d) = &s.anisotropy.direction {
                let k = d.factor;
                let path = self.texture(&mat, &format!("T_{n}_anisotropyDirection"), d, [k; 4], [0.0; 4]);
                let _ = writeln!(inputs, "            float2 inputs:{}.connect = <{path}>", p("anisotropyDirection"));
            }
            self.scalar(&mut inputs, &mat, &p("density"), &layer.macro_.density);
            self.scalar(&mut inputs, &mat, &p("thickness"), &layer.macro_.thickness);
            let md = &layer.medium;
            self.color(&mut inputs, &mat, &p("albedo"), &md.albedo);
            self.scalar(&mut inputs, &mat, &p("metalness"), &md.metalness);
            let _ = writeln!(inputs, "            float inputs:{} = {}", p("ior"), f(md.specular.ior));
            self.color(&mut inputs, &mat, &p("specularColor"), &md.specular.color);
            self.scalar(&mut inputs, &mat, &p("specularStrength"), &md.specular.strength);
            self.color(&mut inputs, &mat, &p("sheenColor"), &md.sheen.color);
            self.scalar(&mut inputs, &mat, &p("sheenRoughness"), &md.sheen.roughness);
            self.scalar(&mut inputs, &mat, &p("transmittance"), &md.transmittance);
            let _ = writeln!(inputs, "            color3f inputs:{} = {}", p("absorptionColor"), v3(md.absorption.color));
            let _ = writeln!(
                inputs,
                "            float inputs:{} = {}",
                p("absorptionDistance"),
                f(md.absorption.distance.unwrap_or(0.0))
            );
            let _ = writeln!(inputs, "            float inputs:{} = {}", p("scattering"), f(md.scattering.factor()));
            let _ = writeln!(inputs, "            float inputs:{} = {}", p("dispersion"), f(md.dispersion));
            self.scalar(&mut inputs, &mat, &p("diffuseTransmission"), &md.diffuse_transmission);
            self.color(&mut inputs, &mat, &p("diffuseTransmissionColor"), &md.diffuse_transmission_color);
            if let Some(tf) = &layer.thin_film {
                self.scalar(&mut inputs, &mat, &p("thinFilmIntensity"), &tf.intensity);
                let _ = writeln!(inputs, "            float inputs:{} = {}", p("thinFilmIor"), f(tf.ior));
                let _ = writeln!(inputs, "            float inputs:{} = {}", p("thinFilmThicknessMin"), f(tf.thickness_min));
                let _ = writeln!(inputs, "            float inputs:{} = {}", p("thinFilmThicknessMax"), f(tf.thickness_max));
                if let Some(t) = &tf.thickness {
                    let path = self.texture(&mat, &format!("T_{n}_thinFilmThickness"), t, [t.factor; 4], [0.0; 4]);
                    let _ = writeln!(inputs, "            float inputs:{}.connect = <{path}>", p("thinFilmThickness"));
                }
            }
        }
        self.color(&mut inputs, &mat, "emission", &m.emission);
        if let Some(o) = &m.occlusion {
            let path = self.texture(&mat, "T_occlusion", o, [o.factor; 4], [0.0; 4]);
            let _ = writeln!(inputs, "            float inputs:occlusion.connect = <{path}>");
        }
        let (mode, cutoff) = match m.alpha {
            AlphaMode::Opaque => ("opaque", 0.5),
            AlphaMode::Mask { cutoff } => ("mask", cutoff),
            AlphaMode::Blend => ("blend", 0.5),
        };
        let _ = writeln!(inputs, "            token inputs:alphaMode = \"{mode}\"");
        let _ = writeln!(inputs, "            float inputs:alphaCutoff = {}", f(cutoff));
        let path = match m.transmission {
            TransmissionPath::Auto => "auto",
            TransmissionPath::Blend => "blend",
            TransmissionPath::DualSource => "dual_source",
            TransmissionPath::Refraction => "refraction",
        };
        let _ = writeln!(inputs, "            token inputs:transmissionPath = \"{path}\"");
        let _ = writeln!(inputs, "            bool inputs:doubleSided = {}", m.double_sided as u8);
        let _ = writeln!(
            self.out,
            "        def Shader \"Layered\" (\n            prepend apiSchemas = [{}]\n        ) {{",
            schemas.join(", ")
        );
        let _ = writeln!(self.out, "            uniform token info:id = \"lacquer_layered\"");
        self.out.push_str(&inputs);
        let _ = writeln!(self.out, "            token outputs:surface\n        }}\n    }}");
    }
}

fn matrix(m: &[[f32; 4]; 4]) -> String {
    // glam's columns are USD's rows (row vectors).
    let rows: Vec<String> = m.iter().map(|c| format!("({}, {}, {}, {})", f(c[0]), f(c[1]), f(c[2]), f(c[3]))).collect();
    format!("( {} )", rows.join(", "))
}

fn list<T>(items: &[T], each: impl Fn(&T) -> String) -> String {
    let v: Vec<String> = items.iter().map(each).collect();
    format!("[{}]", v.join(", "))
}

/// A transform whose -Z is `dir` (USD lights shine along -Z).
fn aim(position: [f32; 3], dir: [f32; 3]) -> [[f32; 4]; 4] {
    let z = -glam::Vec3::from(dir).normalize_or(glam::Vec3::NEG_Y);
    let x = z.any_orthonormal_vector();
    let y = z.cross(x);
    let p = glam::Vec3::from(position);
    glam::Mat4::from_cols(x.extend(0.0), y.extend(0.0), z.extend(0.0), p.extend(1.0)).to_cols_array_2d()
}

fn light(o: &mut String, i: usize, l: &Light) {
    let (ty, shaping) = match l.kind {
        LightKind::Directional => ("DistantLight", None),
        LightKind::Point => ("SphereLight", None),
        LightKind::Spot { inner_cone_angle, outer_cone_angle } => {
            ("SphereLight", Some((outer_cone_angle.to_degrees(), 1.0 - inner_cone_angle / outer_cone_angle.max(1e-6))))
        }
    };
    let schemas = if shaping.is_some() { " (\n        prepend apiSchemas = [\"ShapingAPI\"]\n    )" } else { "" };
    let _ = writeln!(o, "    def {ty} \"L{i}\"{schemas} {{");
    // A normalized SphereLight's luminance is spread over its area 4πr² and seen from afar
    // over πr² (UsdLuxEmission::sphere_intensity): I = intensity / 4, whatever the radius.
    let intensity = if ty == "SphereLight" { 4.0 * l.intensity } else { l.intensity };
    let _ = writeln!(o, "        float inputs:intensity = {}", f(intensity));
    let _ = writeln!(o, "        color3f inputs:color = {}", v3(l.color));
    if ty == "SphereLight" {
        let _ = writeln!(o, "        float inputs:radius = 0.001\n        bool inputs:normalize = 1");
    } else {
        let _ = writeln!(o, "        float inputs:angle = 0");
    }
    if let Some((angle, softness)) = shaping {
        let _ = writeln!(o, "        float inputs:shaping:cone:angle = {}", f(angle));
        let _ = writeln!(o, "        float inputs:shaping:cone:softness = {}", f(softness));
    }
    let _ = writeln!(o, "        matrix4d xformOp:transform = {}", matrix(&aim(l.position, l.direction)));
    let _ = writeln!(o, "        uniform token[] xformOpOrder = [\"xformOp:transform\"]\n    }}");
}

/// The scene as a `.usda` named `stem.usda`, plus its textures as `stem_tex/N.png`.
pub fn write(scene: &Scene, stem: &str) -> Result<Vec<File>, Error> {
    let mut files = Vec::new();
    let mut png_names = Vec::new();
    for (i, t) in scene.textures.iter().enumerate() {
        let (w, h) = (t.info.width, t.info.height);
        let img = image::RgbaImage::from_fn(w, h, |x, y| {
            let p = t.pixels.get((y * w + x) as usize);
            let b = |c: f32| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
            let enc = |c: f32| match t.info.color_space {
                ColorSpace::Srgb => lacquer_importer::srgb_encode(c),
                _ => b(c),
            };
            image::Rgba([enc(p[0]), enc(p[1]), enc(p[2]), b(p[3])])
        });
        let bytes = crate::samples::png(image::DynamicImage::ImageRgba8(img))?;
        let name = format!("{stem}_tex/{i}.png");
        png_names.push(format!("./{name}"));
        files.push((name, bytes));
    }
    let mut mat_names: Vec<String> = Vec::new();
    for m in &scene.materials {
        let mut n: String = m.name.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
        if n.is_empty() || n.starts_with(|c: char| c.is_ascii_digit()) {
            n = format!("M_{n}");
        }
        while mat_names.contains(&n) {
            n.push('_');
        }
        mat_names.push(n);
    }
    let mut w = Writer { scene, png_names, mat_names, out: String::new() };
    w.out.push_str("#usda 1.0\n(\n    doc = \"Generated by cargo xtask generate-samples from the glTF sample of the same name\"\n    upAxis = \"Y\"\n    metersPerUnit = 1\n    defaultPrim = \"Sample\"\n)\n\n");
    w.out.push_str("def Scope \"Looks\" {\n");
    for (i, m) in scene.materials.iter().enumerate() {
        w.material(i, m);
    }
    w.out.push_str("}\n\nclass \"Prototypes\" {\n");
    for (i, m) in scene.meshes.iter().enumerate() {
        let o = &mut w.out;
        let _ = writeln!(o, "    def Xform \"P{i}\" {{\n        def Mesh \"geo\" (\n            prepend apiSchemas = [\"MaterialBindingAPI\"]\n        ) {{");
        let _ = writeln!(o, "            int[] faceVertexCounts = {}", list(&vec![3; m.indices.len() / 3], |c| c.to_string()));
        let _ = writeln!(o, "            int[] faceVertexIndices = {}", list(&m.indices, |c| c.to_string()));
        let _ = writeln!(o, "            point3f[] points = {}", list(&m.positions, |p| v3(*p)));
        let _ = writeln!(
            o,
            "            normal3f[] primvars:normals = {} (\n                interpolation = \"vertex\"\n            )",
            list(&m.normals, |p| v3(*p))
        );
        // glTF's v down -> USD's t up.
        let _ = writeln!(
            o,
            "            texCoord2f[] primvars:st = {} (\n                interpolation = \"vertex\"\n            )",
            list(&m.uv0, |u| format!("({}, {})", f(u[0]), f(1.0 - u[1])))
        );
        if let Some(uv1) = &m.uv1 {
            let _ = writeln!(
                o,
                "            texCoord2f[] primvars:st1 = {} (\n                interpolation = \"vertex\"\n            )",
                list(uv1, |u| format!("({}, {})", f(u[0]), f(1.0 - u[1])))
            );
        }
        let _ = writeln!(o, "            uniform bool doubleSided = 0");
        if let Some(mi) = m.material {
            let _ = writeln!(o, "            rel material:binding = </Looks/{}>", w.mat_names[mi]);
        }
        let _ = writeln!(o, "        }}\n    }}");
    }
    w.out.push_str("}\n\ndef Xform \"Sample\" {\n");
    for (i, inst) in scene.instances.iter().enumerate() {
        let o = &mut w.out;
        let _ = writeln!(
            o,
            "    def Xform \"I{i}\" (\n        instanceable = true\n        prepend references = </Prototypes/P{}>\n    ) {{",
            inst.mesh
        );
        let _ = writeln!(o, "        matrix4d xformOp:transform = {}", matrix(&inst.transform));
        let _ = writeln!(o, "        uniform token[] xformOpOrder = [\"xformOp:transform\"]\n    }}");
    }
    for (i, l) in scene.lights.iter().enumerate() {
        light(&mut w.out, i, l);
    }
    w.out.push_str("}\n");
    files.insert(0, (format!("{stem}.usda"), w.out.into_bytes()));
    Ok(files)
}

/// Every sample as USD, from the glTF bytes the generator made.
pub fn build_all(gltf: &[(&'static str, Vec<u8>)]) -> Result<Vec<File>, Error> {
    let mut out = Vec::new();
    for (name, bytes) in gltf {
        let scene = lacquer_importer::load_bytes(bytes, std::path::Path::new("."), name, &Default::default())?;
        let stem = name.trim_end_matches(".glb");
        out.extend(write(&scene, stem)?);
    }
    Ok(out)
}

/// A scaling benchmark's scene: a USD PointInstancer of `count` copies of one 192-triangle
/// torus (12 x 8 quads) with one UsdPreviewSurface, on a cubic grid, each copy turned
/// about its own axis (so that instances differ by more than a translation).
pub fn point_instanced(count: u32) -> String {
    let (segments, rings) = (12u32, 8u32);
    let mut points = Vec::new();
    for i in 0..segments {
        let u = i as f32 / segments as f32 * std::f32::consts::TAU;
        for j in 0..rings {
            let v = j as f32 / rings as f32 * std::f32::consts::TAU;
            let r = 1.0 + 0.35 * v.cos();
            points.push([r * u.cos(), 0.35 * v.sin(), r * u.sin()]);
        }
    }
    let mut indices = Vec::new();
    for i in 0..segments {
        for j in 0..rings {
            let at = |a: u32, b: u32| (a % segments) * rings + b % rings;
            indices.extend([at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)]);
        }
    }
    let side = (count as f64).cbrt().ceil() as u32;
    let mut positions = Vec::with_capacity(count as usize);
    let mut orientations = Vec::with_capacity(count as usize);
    for k in 0..count {
        let (x, y, z) = (k % side, (k / side) % side, k / (side * side));
        positions.push([x as f32 * 3.0, y as f32 * 3.0, z as f32 * 3.0]);
        let half = k as f32 * 0.37;
        // (real, i, j, k): a turn about x by 2 * half.
        orientations.push(format!("({}, {}, 0, 0)", f(half.cos()), f(half.sin())));
    }
    format!(
        r#"#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)
def Xform "World" {{
    def PointInstancer "copies" {{
        point3f[] positions = {positions}
        quath[] orientations = [{orientations}]
        int[] protoIndices = [{proto}]
        rel prototypes = [</World/copies/Protos/torus>]
        def Scope "Protos" {{
            def Mesh "torus" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
                uniform token subdivisionScheme = "none"
                int[] faceVertexCounts = [{counts}]
                int[] faceVertexIndices = [{indices}]
                point3f[] points = {points}
                rel material:binding = </World/Looks/red>
            }}
        }}
    }}
    def Scope "Looks" {{
        def Material "red" {{
            token outputs:surface.connect = </World/Looks/red/surface.outputs:surface>
            def Shader "surface" {{
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor = (0.8, 0.2, 0.1)
                float inputs:roughness = 0.4
                token outputs:surface
            }}
        }}
    }}
}}
"#,
        positions = list(&positions, |p| v3(*p)),
        orientations = orientations.join(", "),
        proto = vec!["0"; count as usize].join(", "),
        counts = vec!["4"; indices.len() / 4].join(", "),
        indices = indices.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(", "),
        points = list(&points, |p| v3(*p)),
    )
}
