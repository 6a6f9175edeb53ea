//! Features: which optional parts of the lighting model a shader contains. Each names a
//! `// #if FEATURE` block of the prelude or of the layer template; a shader keeps only the
//! blocks of its features, so what a material does not need is never emitted. The
//! unoptimised shader has every feature; the passes (`passes.rs`) turn them off.

use serde::Serialize;

/// What one layer's instance of the layer functions (`wgsl/layer.wgsl`) contains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct LayerFeatures {
    /// The Lambertian diffuse lobe.
    pub diffuse: bool,
    /// The GGX lobe (off: a Lambertian lobe of the same directional albedo).
    pub specular: bool,
    pub sheen: bool,
    pub anisotropy: bool,
    pub thin_film: bool,
    pub diffuse_transmission: bool,
    /// The layers below are shaded with the view and light directions bent by this
    /// layer's interface (refraction between layers).
    pub refraction: bool,
    /// This layer's scattering blurs the layers seen through it.
    pub blur: bool,
    /// Light crosses this layer's medium to the layers below (off: only what it does not
    /// cover passes).
    pub transmission: bool,
    /// Beer-Lambert absorption in this layer's medium.
    pub absorption: bool,
    /// The layer covers only part of what is under it (density < 1): the talk's
    /// geometric opacity.
    pub coverage: bool,
}

impl LayerFeatures {
    pub const ALL: LayerFeatures = LayerFeatures {
        diffuse: true,
        specular: true,
        sheen: true,
        anisotropy: true,
        thin_film: true,
        diffuse_transmission: true,
        refraction: true,
        blur: true,
        transmission: true,
        absorption: true,
        coverage: true,
    };
}

/// What a whole shader contains: the union of its layers' features, plus what is
/// decided for the material or the scene.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
pub struct Features {
    pub diffuse: bool,
    pub specular: bool,
    /// Some layer has a sheen lobe.
    pub sheen: bool,
    /// Some layer's lobe is anisotropic.
    pub anisotropy: bool,
    /// Some layer has a thin film; the shader then binds the thin-film LUT.
    pub thin_film: bool,
    /// Some layer passes part of its diffuse light through.
    pub diffuse_transmission: bool,
    pub transmission: bool,
    pub absorption: bool,
    pub coverage: bool,
    /// The material refracts the opaque scene (`BlendMode::Refraction`): `interface::refraction`'s group.
    pub refraction: bool,
    /// The refracted background is read at a mip that follows roughness and scattering.
    pub blurry_refraction: bool,
    /// The vertex stage passes the tangent frame (normal maps, anisotropy).
    pub tangents: bool,
    /// The mesh has COLOR_0, which multiplies the base colour: the mesh's choice, not
    /// the material's (`CompileOptions::vertex_color`), so one material drawn on meshes
    /// with and without it has two variants.
    pub vertex_color: bool,
    /// What the layers pass to those below is RGB (else one channel).
    pub rgb_transmission: bool,
    /// Punctual lights: the light loop.
    pub lights: bool,
    /// Point or spot lights (their falloff and cone), not only directional ones.
    pub positional_lights: bool,
    /// The light loop reads the shadow maps of the scene's strongest directional and spot
    /// lights (`interface::frame::SHADOW_MAP`): the scene's choice, not the material's (set
    /// from `CompileOptions::shadows`, as `multisampled`).
    pub shadows: bool,
    /// Inputs of literal value are written into each layer's functions instead of
    /// passed to them (not a `// #if` block: code generation's choice).
    pub inline_inputs: bool,
    /// The render target has several samples per pixel, so refraction reads a
    /// multisampled depth buffer: the renderer's choice, not the material's (set from
    /// `CompileOptions::multisampled`; `ALL` and the options default to the renderer's
    /// 4x, `Features::default()`, for shaders that never refract, to one sample).
    pub multisampled: bool,
    /// The shader also has the AOV pass's entry point (`aov_fs`): asked for by the
    /// render, not the material.
    pub aovs: bool,
    /// The specular lobe's multiple-scattering compensation (split-sum DFG energy):
    /// always on (`CompileOptions::multiple_scattering`); off only to measure what it
    /// does (the white furnace then loses energy).
    pub multiple_scattering: bool,
    /// The texture coordinate sets (TEXCOORD_0 ..) the vertex stage passes: those a
    /// texture of the shader reads (code generation's choice, as `inline_inputs`); every
    /// set it passes costs each triangle its interpolation.
    pub uv_sets: [bool; lacquer_schema::UV_SETS as usize],
}

impl Features {
    /// Everything: the unoptimised uber-shader's material-level features (refraction
    /// follows the blend path, not the optimisation).
    pub const ALL: Features = Features {
        diffuse: true,
        specular: true,
        sheen: true,
        anisotropy: true,
        thin_film: true,
        diffuse_transmission: true,
        transmission: true,
        absorption: true,
        coverage: true,
        refraction: false,
        blurry_refraction: true,
        tangents: true,
        vertex_color: false,
        rgb_transmission: true,
        lights: true,
        positional_lights: true,
        shadows: true,
        inline_inputs: false,
        multisampled: true,
        aovs: false,
        multiple_scattering: true,
        uv_sets: [true; lacquer_schema::UV_SETS as usize],
    };

    /// The material's features with the layer-level ones replaced by `layer`'s: what a
    /// layer's instance of the layer template is specialised for.
    pub fn for_layer(&self, layer: &LayerFeatures) -> Features {
        Features {
            diffuse: layer.diffuse,
            specular: layer.specular,
            sheen: layer.sheen,
            anisotropy: layer.anisotropy,
            thin_film: layer.thin_film,
            diffuse_transmission: layer.diffuse_transmission,
            transmission: layer.transmission,
            absorption: layer.absorption,
            coverage: layer.coverage,
            ..*self
        }
    }

    /// The material-level features with the layer-level ones the union of `layers`'.
    pub fn with_layers(&self, layers: &[LayerFeatures]) -> Features {
        let any = |f: fn(&LayerFeatures) -> bool| layers.iter().any(f);
        Features {
            diffuse: any(|l| l.diffuse),
            specular: any(|l| l.specular),
            sheen: any(|l| l.sheen),
            anisotropy: any(|l| l.anisotropy),
            thin_film: any(|l| l.thin_film),
            diffuse_transmission: any(|l| l.diffuse_transmission),
            transmission: any(|l| l.transmission),
            absorption: any(|l| l.absorption),
            coverage: any(|l| l.coverage),
            ..*self
        }
    }

    fn enabled(&self, name: &str) -> Option<bool> {
        match name {
            "DIFFUSE" => Some(self.diffuse),
            "SPECULAR" => Some(self.specular),
            "SHEEN" => Some(self.sheen),
            "ANISOTROPY" => Some(self.anisotropy),
            "THIN_FILM" => Some(self.thin_film),
            "DIFFUSE_TRANSMISSION" => Some(self.diffuse_transmission),
            "REFRACTION" => Some(self.refraction),
            "BLURRY_REFRACTION" => Some(self.blurry_refraction),
            "TANGENTS" => Some(self.tangents),
            "VERTEX_COLOR" => Some(self.vertex_color),
            "RGB_TRANSMISSION" => Some(self.rgb_transmission),
            "LIGHTS" => Some(self.lights),
            "POSITIONAL_LIGHTS" => Some(self.positional_lights),
            "SHADOWS" => Some(self.shadows),
            "TRANSMISSION" => Some(self.transmission),
            "ABSORPTION" => Some(self.absorption),
            "COVERAGE" => Some(self.coverage),
            "MULTISAMPLED" => Some(self.multisampled),
            "AOVS" => Some(self.aovs),
            "MULTIPLE_SCATTERING" => Some(self.multiple_scattering),
            "UV0" => Some(self.uv_sets[0]),
            "UV1" => Some(self.uv_sets[1]),
            "UV2" => Some(self.uv_sets[2]),
            "UV3" => Some(self.uv_sets[3]),
            _ => None,
        }
    }

    /// A condition of `// #if`: features, each optionally negated with `!`, joined by
    /// `||` or by `&&` (not both).
    fn condition(&self, text: &str) -> Option<bool> {
        let term = |t: &str| {
            let t = t.trim();
            match t.strip_prefix('!') {
                Some(name) => self.enabled(name.trim()).map(|v| !v),
                None => self.enabled(t),
            }
        };
        if text.contains("||") && text.contains("&&") {
            return None;
        }
        if text.contains("||") {
            text.split("||").map(term).try_fold(false, |acc, v| v.map(|v| acc || v))
        } else {
            text.split("&&").map(term).try_fold(true, |acc, v| v.map(|v| acc && v))
        }
    }
}

/// Keeps the lines of `source` whose enclosing `// #if CONDITION` blocks all hold.
/// Blocks nest; an unknown feature name, a malformed condition or an unbalanced block is
/// an error.
pub fn specialise(source: &str, features: &Features) -> Result<String, String> {
    let mut out = String::with_capacity(source.len());
    let mut stack: Vec<bool> = Vec::new();
    for (n, line) in source.lines().enumerate() {
        let t = line.trim();
        if let Some(cond) = t.strip_prefix("// #if ") {
            let on = features.condition(cond).ok_or_else(|| format!("line {}: bad condition `{cond}`", n + 1))?;
            stack.push(on);
        } else if t == "// #endif" {
            stack.pop().ok_or_else(|| format!("line {}: #endif without #if", n + 1))?;
        } else if stack.iter().all(|&on| on) {
            out.push_str(line);
            out.push('\n');
        }
    }
    if !stack.is_empty() {
        return Err("unterminated #if block".into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_follow_the_features_and_nest() {
        let src = "a\n// #if SHEEN\nb\n// #if SHEEN\nc\n// #endif\n// #endif\nd\n";
        let sheen = |sheen| Features { sheen, ..Default::default() };
        assert_eq!(specialise(src, &sheen(false)).unwrap(), "a\nd\n");
        assert_eq!(specialise(src, &sheen(true)).unwrap(), "a\nb\nc\nd\n");
    }

    #[test]
    fn conditions_negate_and_combine() {
        let f = Features { sheen: true, ..Default::default() };
        let keep = |cond: &str| specialise(&format!("// #if {cond}\nx\n// #endif\n"), &f).unwrap() == "x\n";
        assert!(keep("SHEEN"));
        assert!(!keep("!SHEEN"));
        assert!(keep("!SPECULAR"));
        assert!(keep("SPECULAR || SHEEN"));
        assert!(!keep("SPECULAR && SHEEN"));
        assert!(keep("!SPECULAR && SHEEN"));
    }

    #[test]
    fn unknown_and_unbalanced_blocks_are_errors() {
        assert!(specialise("// #if NOPE\n// #endif\n", &Features::default()).is_err());
        assert!(specialise("// #if SHEEN || DIFFUSE && SPECULAR\n// #endif\n", &Features::default()).is_err());
        assert!(specialise("// #if SHEEN\n", &Features::default()).is_err());
        assert!(specialise("// #endif\n", &Features::default()).is_err());
    }

    #[test]
    fn the_prelude_and_the_layer_template_specialise_for_every_feature_set() {
        // `specialise` checks every condition's names and every block's balance whatever
        // the values, so the extremes stand for every feature set.
        for bits in [0u32, (1 << 21) - 1] {
            let b = |i: u32| bits & (1 << i) != 0;
            let f = Features {
                diffuse: b(0),
                specular: b(1),
                sheen: b(2),
                anisotropy: b(3),
                thin_film: b(4),
                diffuse_transmission: b(5),
                refraction: b(6),
                blurry_refraction: b(7),
                tangents: b(8),
                rgb_transmission: b(9),
                lights: b(10),
                transmission: b(11),
                absorption: b(12),
                coverage: b(13),
                positional_lights: b(14),
                inline_inputs: false,
                multisampled: b(15),
                aovs: b(16),
                multiple_scattering: b(17),
                vertex_color: b(18),
                uv_sets: [b(19); lacquer_schema::UV_SETS as usize],
                shadows: b(20),
            };
            specialise(&crate::PRELUDE, &f).unwrap();
            specialise(crate::LAYER_TEMPLATE, &f).unwrap();
        }
    }
}
