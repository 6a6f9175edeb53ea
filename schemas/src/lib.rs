//! The one thing every Lacquer stage shares: the layered material model and the scene.

pub mod camera;
pub mod codes;
pub mod color;
pub mod environment;
pub mod inflight;
pub mod limits;
pub mod material;
pub mod ranges;
pub mod scene;

pub use material::*;
pub use ranges::{sanitize_material, Origin, Origins};
pub use scene::*;

/// Where the checked-in JSON Schema of [`MaterialDocument`] lives, relative to this crate.
pub const SCHEMA_FILE: &str = "lacquer-material.schema.json";

/// The JSON Schema of the native material format, generated from the types.
pub fn json_schema() -> serde_json::Value {
    let schema = schemars::schema_for!(MaterialDocument);
    serde_json::to_value(schema).expect("a schema is plain JSON")
}

/// The schema as the checked-in file holds it (pretty, newline at the end).
pub fn json_schema_text() -> String {
    let mut s = serde_json::to_string_pretty(&json_schema()).expect("a schema is plain JSON");
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn textured_material() -> Material {
        let mut m = Material { name: "painted".into(), ..Default::default() };
        m.layers.insert(
            0,
            Layer {
                name: "clearcoat".into(),
                macro_: Macro { density: Param::Constant(0.7), thickness: Param::Constant(0.0) },
                medium: Medium { transmittance: Param::Constant(1.0), ..Default::default() },
                ..Default::default()
            },
        );
        let base = m.layers.last_mut().unwrap();
        base.medium.albedo = Param::Texture(TextureBinding {
            texture: 0,
            channels: Channels::Rgb,
            factor: [0.8, 0.5, 0.2],
            uv_set: 1,
            uv_transform: Some(UvTransform { offset: [0.5, 0.0], rotation: 0.3, scale: [2.0, 2.0] }),
        });
        base.surface.roughness =
            Param::Texture(TextureBinding { texture: 1, channels: Channels::G, factor: 0.9, uv_set: 0, uv_transform: None });
        base.thin_film = Some(ThinFilm { intensity: Param::Constant(1.0), ..Default::default() });
        m.alpha = AlphaMode::Mask { cutoff: 0.25 };
        m
    }

    #[test]
    fn serde_round_trip_keeps_every_field() {
        let doc = MaterialDocument {
            version: MaterialDocument::VERSION,
            source: Some("x.gltf".into()),
            materials: vec![textured_material(), Material::default()],
            textures: vec![TextureInfo {
                name: "albedo".into(),
                source: "albedo.png".into(),
                width: 4,
                height: 2,
                color_space: ColorSpace::Srgb,
                sampler: Sampler::default(),
                stats: Some(TextureStats { min: [0.0; 4], max: [1.0; 4], constant: false, black: false, monochrome: true }),
            }],
            diagnostics: vec![Diagnostic {
                severity: Severity::Warning,
                code: "parameter-out-of-range".into(),
                location: "/materials/0".into(),
                message: "clamped".into(),
            }],
            scene: None,
            material_variants: vec!["midnight".into()],
        };
        let text = serde_json::to_string(&doc).unwrap();
        let back: MaterialDocument = serde_json::from_str(&text).unwrap();
        assert_eq!(doc, back);
    }

    #[test]
    fn missing_fields_take_the_model_defaults() {
        let m: Material = serde_json::from_str(r#"{"name":"plain"}"#).unwrap();
        assert_eq!(m.layers, vec![Layer::default()]);
        let l: Layer = serde_json::from_str(r#"{"surface":{"roughness":0.25}}"#).unwrap();
        assert_eq!(l.surface.roughness, Param::Constant(0.25));
        assert_eq!(l.medium, Medium::default());
    }

    #[test]
    fn unknown_fields_are_refused() {
        let err = serde_json::from_str::<Layer>(r#"{"roughnes":0.25}"#).unwrap_err();
        assert!(err.to_string().contains("roughnes"), "{err}");
    }

    #[test]
    fn checked_in_schema_matches_the_types() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(SCHEMA_FILE);
        let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            checked_in == json_schema_text(),
            "{} is out of date with the model's types: run `lacquer schema > schemas/{}`",
            path.display(),
            SCHEMA_FILE
        );
    }
}
