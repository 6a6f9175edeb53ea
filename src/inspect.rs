//! `lacquer inspect`: the imported materials in the model and the scene around them
//! (units, bounds, environment, lights, cameras), as text or as JSON that validates
//! against schemas/lacquer-material.schema.json.

use std::path::Path;

use lacquer_schema::{AlphaMode, Param, Scene};

use crate::error::CliError;
use crate::InputArgs;

fn scalar(p: &Param<f32>) -> String {
    match p {
        Param::Constant(v) => format!("{v}"),
        Param::Texture(b) => format!("texture {}.{} x {}", b.texture, b.channels.swizzle(), b.factor),
    }
}

fn color(p: &Param<[f32; 3]>) -> String {
    match p {
        Param::Constant(v) => format!("({}, {}, {})", v[0], v[1], v[2]),
        Param::Texture(b) => format!("texture {}.{} x {:?}", b.texture, b.channels.swizzle(), b.factor),
    }
}

fn print_text(scene: &Scene) {
    println!("{}", scene.source);
    let triangles: usize = scene.meshes.iter().map(|m| m.indices.len() / 3).sum();
    println!(
        "  {} meshes, {} instances, {} triangles, {} cameras",
        scene.meshes.len(),
        scene.instances.len(),
        triangles,
        scene.cameras.len()
    );
    let summary = scene.summary();
    match &summary.units {
        Some(u) => println!("  units: {} m per unit, {} up", u.meters_per_unit, u.up_axis),
        None => println!("  units: not stated"),
    }
    match summary.bounds {
        Some([lo, hi]) => println!("  bounds: {lo:?} .. {hi:?} (m, Y up)"),
        None => println!("  bounds: none (nothing to draw)"),
    }
    println!("  environment: {}", summary.environment);
    for l in &summary.lights {
        let cone = l.cone_degrees.map_or(String::new(), |[i, o]| format!(", cone {i}..{o} deg"));
        println!(
            "light `{}`: {} {} {} x {:?}, at {:?}, towards {:?}{cone}",
            l.name, l.kind, l.intensity, l.unit, l.color, l.position, l.direction
        );
    }
    for c in &summary.cameras {
        println!(
            "camera `{}`: at {:?}, towards {:?}, vertical fov {} deg, near {}{}",
            c.name,
            c.position,
            c.direction,
            c.yfov_degrees,
            c.znear,
            c.zfar.map_or(String::new(), |f| format!(", far {f}"))
        );
    }
    if !scene.material_variants.is_empty() {
        let names: Vec<String> = scene.material_variants.iter().map(|v| format!("`{v}`")).collect();
        println!("  material variants (--variant NAME): {}", names.join(", "));
    }
    for (i, m) in scene.materials.iter().enumerate() {
        let alpha = match m.alpha {
            AlphaMode::Opaque => "opaque".to_string(),
            AlphaMode::Mask { cutoff } => format!("mask < {cutoff}"),
            AlphaMode::Blend => "blend".to_string(),
        };
        println!("material {i} `{}`: {alpha}{}", m.name, if m.double_sided { ", double-sided" } else { "" });
        for (j, l) in m.layers.iter().enumerate() {
            println!(
                "  layer {j} {:<10} roughness {}, density {}, albedo {}, metalness {}, ior {}, transmittance {}{}",
                l.name,
                scalar(&l.surface.roughness),
                scalar(&l.macro_.density),
                color(&l.medium.albedo),
                scalar(&l.medium.metalness),
                l.medium.specular.ior,
                scalar(&l.medium.transmittance),
                if l.surface.normal.is_some() { ", normal map" } else { "" }
            );
        }
    }
    for (i, t) in scene.textures.iter().enumerate() {
        let stats = match t.info.stats {
            None => "not decoded".to_string(),
            Some(s) => {
                let mut flags = Vec::new();
                if s.constant {
                    flags.push("constant");
                }
                if s.black {
                    flags.push("black");
                }
                if s.monochrome {
                    flags.push("monochrome");
                }
                format!("min {:?} max {:?} {}", s.min, s.max, flags.join(" "))
            }
        };
        println!(
            "texture {i} `{}` {}x{} {:?} from {}: {stats}",
            t.info.name, t.info.width, t.info.height, t.info.color_space, t.info.source
        );
    }
    for d in &scene.diagnostics {
        println!("{:?} [{}] {}: {}", d.severity, d.code, d.location, d.message);
    }
}

pub fn run(asset: &Path, json: bool, materials_only: bool, input: &InputArgs) -> Result<(), CliError> {
    let opts = lacquer_importer::ImportOptions { geometry: !materials_only, ..input.import_options() };
    let scene = match lacquer_importer::load(asset, &opts) {
        // A file shipped without its buffers or images (material definitions, say) still
        // shows its materials: read them alone and say what could not be read.
        Err(e @ lacquer_importer::ImportError::Resource { .. }) if !materials_only => {
            let mut scene = lacquer_importer::load(asset, &lacquer_importer::ImportOptions { geometry: false, ..opts })?;
            scene.diagnostics.push(lacquer_schema::Diagnostic {
                severity: lacquer_schema::Severity::Warning,
                code: "resources-missing".into(),
                location: String::new(),
                message: format!("{e}; materials only: no geometry, textures not decoded"),
            });
            scene
        }
        other => other?,
    };
    if json {
        let doc = lacquer_schema::MaterialDocument { scene: Some(scene.summary()), ..scene.material_document() };
        let text = serde_json::to_string_pretty(&doc)
            .map_err(|e| CliError::Output(format!("serialising {}: {e}", asset.display())))?;
        println!("{text}");
        for d in &scene.diagnostics {
            eprintln!("{}: {:?} [{}] {}: {}", scene.source, d.severity, d.code, d.location, d.message);
        }
    } else {
        print_text(&scene);
    }
    Ok(())
}
