//! WGSL generation: the prelude plus one fragment entry point per material, with every
//! constant inlined and a texture binding only where a parameter is textured.

use std::fmt::Write;

use lacquer_schema::{AlphaMode, Layer, Material, Param, TextureBinding, TextureInfo};

use crate::features::{specialise, Features, LayerFeatures};
use crate::passes::Plan;
use crate::{interface, BlendMode, CompileError, LAYER_TEMPLATE, PRELUDE};

pub struct Generated {
    pub wgsl: String,
    pub textures: Vec<usize>,
    pub features: Features,
    /// The material's values, when they are read from its uniform (shared variants).
    pub params: Vec<interface::material::Param>,
}

/// Where a material's values go in its shader.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Constants {
    /// Every value a literal: the shader is this material's alone.
    Inline,
    /// Every value read from the material's uniform: materials that differ only in
    /// values share the shader (and the pipeline).
    Uniform,
}

/// Collects the texture reads of one material so each (texture, UV) pair is sampled
/// once, at the top of the entry point (implicit derivatives need uniform control flow).
struct Samples<'a> {
    material: &'a Material,
    textures: &'a [TextureInfo],
    /// Scene texture index per binding slot.
    slots: Vec<usize>,
    /// (slot, uv expression) per sample variable.
    reads: Vec<(usize, String)>,
    /// Some: values go to the material's uniform, one vec4 each.
    params: Option<Vec<interface::material::Param>>,
    /// The texture coordinate sets read.
    uv_sets: [bool; lacquer_schema::UV_SETS as usize],
}

impl<'a> Samples<'a> {
    /// A material value: a literal, or a slot of the material's uniform.
    fn num(&mut self, v: f32) -> Result<String, CompileError> {
        let text = lit(v)?;
        Ok(match &mut self.params {
            None => text,
            Some(p) => {
                p.push([v, 0.0, 0.0, 0.0]);
                format!("params.v[{}].x", p.len() - 1)
            }
        })
    }

    fn vec3c(&mut self, v: [f32; 3]) -> Result<String, CompileError> {
        let text = vec3(v)?;
        Ok(match &mut self.params {
            None => text,
            Some(p) => {
                p.push([v[0], v[1], v[2], 0.0]);
                format!("params.v[{}].xyz", p.len() - 1)
            }
        })
    }

    fn error(&self, message: String) -> CompileError {
        CompileError::Material { material: self.material.name.clone(), message }
    }

    /// The variable holding the sample `binding` reads.
    fn read<T>(&mut self, binding: &TextureBinding<T>) -> Result<String, CompileError> {
        if binding.texture >= self.textures.len() {
            return Err(self.error(format!("binds texture {} but the scene has {}", binding.texture, self.textures.len())));
        }
        let slot = match self.slots.iter().position(|&t| t == binding.texture) {
            Some(s) => s,
            None => {
                self.slots.push(binding.texture);
                self.slots.len() - 1
            }
        };
        // The importers keep uv_set below `UV_SETS` (the vertex's sets).
        let set = binding.uv_set.min(lacquer_schema::UV_SETS - 1);
        self.uv_sets[set as usize] = true;
        let base = format!("in.uv{set}");
        let uv = match &binding.uv_transform {
            None => base.clone(),
            Some(t) => format!(
                "uv_transform({base}, vec2f({}, {}), {}, vec2f({}, {}))",
                self.num(t.offset[0])?,
                self.num(t.offset[1])?,
                self.num(t.rotation)?,
                self.num(t.scale[0])?,
                self.num(t.scale[1])?
            ),
        };
        let key = (slot, uv);
        let index = match self.reads.iter().position(|r| *r == key) {
            Some(i) => i,
            None => {
                self.reads.push(key);
                self.reads.len() - 1
            }
        };
        Ok(format!("tex{index}"))
    }

    fn scalar(&mut self, p: &Param<f32>) -> Result<String, CompileError> {
        match p {
            Param::Constant(v) => self.num(*v),
            Param::Texture(b) => {
                let t = self.read(b)?;
                Ok(format!("({t}.{} * {})", b.channels.swizzle(), self.num(b.factor)?))
            }
        }
    }

    fn color(&mut self, p: &Param<[f32; 3]>) -> Result<String, CompileError> {
        match p {
            Param::Constant(v) => self.vec3c(*v),
            Param::Texture(b) => {
                let t = self.read(b)?;
                let sw = b.channels.swizzle();
                let value = if sw.len() == 1 { format!("vec3f({t}.{sw})") } else { format!("{t}.rgb") };
                Ok(format!("({value} * {})", self.vec3c(b.factor)?))
            }
        }
    }
}

/// A WGSL float literal; non-finite constants are refused (WGSL may assume none).
fn lit(v: f32) -> Result<String, CompileError> {
    if !v.is_finite() {
        return Err(CompileError::Material { material: String::new(), message: format!("non-finite constant {v}") });
    }
    let s = format!("{v:?}");
    Ok(if s.contains(['.', 'e']) { s } else { format!("{s}.0") })
}

fn vec3(v: [f32; 3]) -> Result<String, CompileError> {
    Ok(format!("vec3f({}, {}, {})", lit(v[0])?, lit(v[1])?, lit(v[2])?))
}

fn f0_dielectric(layer: &Layer, s: &mut Samples) -> Result<String, CompileError> {
    let spec = &layer.medium.specular;
    let base = ((spec.ior - 1.0) / (spec.ior + 1.0)).powi(2);
    let expr = match (&spec.color, &spec.strength) {
        // KHR_materials_specular: min(F0(ior) * colour, 1) * strength.
        (Param::Constant(c), Param::Constant(k)) => {
            s.vec3c([(base * c[0]).min(1.0) * k, (base * c[1]).min(1.0) * k, (base * c[2]).min(1.0) * k])?
        }
        (c, k) => format!("(min({} * {}, vec3f(1.0)) * {})", s.num(base)?, s.color(c)?, s.scalar(k)?),
    };
    Ok(expr)
}

/// Beer-Lambert coefficient from "the colour light keeps after `distance`":
/// sigma = -ln(colour) / distance; no distance (infinite) is no absorption.
fn absorption_coefficient(a: &lacquer_schema::Absorption) -> [f32; 3] {
    // A colour channel of 0 would be an infinite coefficient: one in 10^4 is as dark as
    // half-float output can show.
    const DARKEST: f32 = 1e-4;
    match a.distance {
        Some(d) if d > 0.0 && d.is_finite() => a.color.map(|c| -(c.clamp(DARKEST, 1.0)).ln() / d),
        _ => [0.0; 3],
    }
}

/// The statements that fill `LayerInputs` for layer `i`, and its shading normal's
/// expression.
fn layer_inputs(
    i: usize,
    layer: &Layer,
    is_substrate: bool,
    material: &Material,
    features: &LayerFeatures,
    vertex_color: bool,
    s: &mut Samples,
) -> Result<(String, String), CompileError> {
    // COLOR_0 multiplies the base colour: the substrate's albedo, and its coverage.
    let tint = vertex_color && is_substrate;
    let alpha = material.alpha;
    let mut out = String::new();
    let w = &mut out;
    let _ = writeln!(w, "    // layer {i}: {}", layer.name);
    let _ = writeln!(w, "    var l{i}: LayerInputs;");
    let normal = match &layer.surface.normal {
        None => "n".to_string(),
        Some(b) => format!("perturb_normal(n, tangent, {}.rgb * 2.0 - vec3f(1.0), {})", s.read(b)?, s.num(b.factor)?),
    };
    let _ = writeln!(w, "    l{i}.normal = {normal};");
    let _ = writeln!(w, "    l{i}.roughness = {};", s.scalar(&layer.surface.roughness)?);
    // The substrate's density is the material's coverage: opaque and masked
    // fragments that survive are fully covered.
    let density = match (is_substrate, alpha) {
        (true, AlphaMode::Opaque) | (true, AlphaMode::Mask { .. }) => "1.0".to_string(),
        _ if tint => format!("clamp({} * in.color.a, 0.0, 1.0)", s.scalar(&layer.macro_.density)?),
        _ => format!("clamp({}, 0.0, 1.0)", s.scalar(&layer.macro_.density)?),
    };
    let _ = writeln!(w, "    l{i}.density = {density};");
    let _ = writeln!(w, "    l{i}.thickness = {};", s.scalar(&layer.macro_.thickness)?);
    if tint {
        let _ = writeln!(w, "    l{i}.albedo = {} * in.color.rgb;", s.color(&layer.medium.albedo)?);
    } else {
        let _ = writeln!(w, "    l{i}.albedo = {};", s.color(&layer.medium.albedo)?);
    }
    let _ = writeln!(w, "    l{i}.metalness = clamp({}, 0.0, 1.0);", s.scalar(&layer.medium.metalness)?);
    let _ = writeln!(w, "    l{i}.f0_dielectric = {};", f0_dielectric(layer, s)?);
    // Only what this layer's instance of the layer functions reads.
    if features.transmission || features.diffuse {
        let _ = writeln!(w, "    l{i}.transmittance = clamp({}, 0.0, 1.0);", s.scalar(&layer.medium.transmittance)?);
    }
    if features.absorption {
        let _ = writeln!(w, "    l{i}.absorption = {};", s.vec3c(absorption_coefficient(&layer.medium.absorption))?);
    }
    if features.blur {
        let _ = writeln!(w, "    l{i}.scattering = {};", s.scalar(&layer.medium.scattering)?);
    }
    if features.anisotropy {
        let a = &layer.surface.anisotropy;
        let _ = writeln!(w, "    l{i}.anisotropy_strength = {};", s.scalar(&a.strength)?);
        // Tangent-space direction: the texture's RG in [-1, 1], or the tangent; then
        // rotated by `rotation` (counter-clockwise).
        let d = match &a.direction {
            None => "vec2f(1.0, 0.0)".to_string(),
            Some(b) => format!("({}.rg * 2.0 - vec2f(1.0))", s.read(b)?),
        };
        let (c, sn) = (a.rotation.cos(), a.rotation.sin());
        let _ = writeln!(
            w,
            "    l{i}.anisotropy_direction = anisotropy_direction(n, tangent, mat2x2f(vec2f({}, {}), vec2f({}, {})) * {d});",
            s.num(c)?,
            s.num(sn)?,
            s.num(-sn)?,
            s.num(c)?
        );
    }
    if features.thin_film {
        match &layer.thin_film {
            None => {
                let _ = writeln!(w, "    l{i}.thin_film_intensity = 0.0;\n    l{i}.thin_film_thickness = 0.0;");
            }
            Some(f) => {
                let _ = writeln!(w, "    l{i}.thin_film_intensity = {};", s.scalar(&f.intensity)?);
                // KHR_materials_iridescence: the texture's G blends min..max; without
                // one the film is at its maximum thickness.
                let thickness = match &f.thickness {
                    None => s.num(f.thickness_max)?,
                    Some(b) => format!(
                        "mix({}, {}, {}.{})",
                        s.num(f.thickness_min)?,
                        s.num(f.thickness_max)?,
                        s.read(b)?,
                        b.channels.swizzle()
                    ),
                };
                let _ = writeln!(w, "    l{i}.thin_film_thickness = {thickness};");
            }
        }
    }
    if features.diffuse_transmission {
        let m = &layer.medium;
        let _ = writeln!(w, "    l{i}.diffuse_transmission = {};", s.scalar(&m.diffuse_transmission)?);
        let _ = writeln!(w, "    l{i}.diffuse_transmission_color = {};", s.color(&m.diffuse_transmission_color)?);
    }
    if features.sheen {
        let _ = writeln!(w, "    l{i}.sheen_color = {};", s.color(&layer.medium.sheen.color)?);
        let _ = writeln!(w, "    l{i}.sheen_roughness = {};", s.scalar(&layer.medium.sheen.roughness)?);
    }
    Ok((out, normal))
}

/// Splits layer `i`'s input statements into those that stay and the (field, literal)
/// pairs of those whose value is a literal expression.
fn split_literals(i: usize, statements: &str) -> (String, Vec<(String, String)>) {
    let prefix = format!("    l{i}.");
    let mut kept = String::new();
    let mut folded = Vec::new();
    for line in statements.lines() {
        let literal = line
            .strip_prefix(&prefix)
            .and_then(|rest| rest.strip_suffix(';'))
            .and_then(|rest| rest.split_once(" = "))
            .filter(|(_, value)| is_literal(value));
        match literal {
            Some((field, value)) => folded.push((field.to_string(), value.to_string())),
            None => {
                kept.push_str(line);
                kept.push('\n');
            }
        }
    }
    (kept, folded)
}

/// Numbers, vectors of numbers and the built-ins naga evaluates at compile time: no
/// variable, uniform or sample.
fn is_literal(expr: &str) -> bool {
    let mut chars = expr.chars().peekable();
    let mut prev_digit = false;
    while let Some(c) = chars.next() {
        if c.is_ascii_alphabetic() || c == '_' {
            let mut word = String::from(c);
            while let Some(&d) = chars.peek() {
                if d.is_ascii_alphanumeric() || d == '_' {
                    word.push(d);
                    chars.next();
                } else {
                    break;
                }
            }
            // `e` of an exponent follows a digit.
            let exponent = prev_digit && word.starts_with('e') && word[1..].chars().all(|d| d.is_ascii_digit());
            if !exponent && !matches!(word.as_str(), "vec3f" | "clamp" | "min" | "max") {
                return false;
            }
            prev_digit = word.ends_with(|d: char| d.is_ascii_digit());
        } else {
            if !(c.is_ascii_digit() || " .,()-+*".contains(c)) {
                return false;
            }
            prev_digit = c.is_ascii_digit();
        }
    }
    true
}

/// `code` with every read of input `field` (`l.field`, whole word) replaced by `value`.
fn substitute_field(code: &str, field: &str, value: &str) -> String {
    let pattern = format!("l.{field}");
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(at) = rest.find(&pattern) {
        let before = rest[..at].chars().next_back();
        let after = rest[at + pattern.len()..].chars().next();
        let word = |c: Option<char>| c.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.');
        out.push_str(&rest[..at]);
        if word(before) || after.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_') {
            out.push_str(&pattern);
        } else {
            out.push('(');
            out.push_str(value);
            out.push(')');
        }
        rest = &rest[at + pattern.len()..];
    }
    out.push_str(rest);
    out
}

/// The relative IOR of a layer's interface: its medium's over the one above.
fn eta(layer: &Layer, above: f32) -> f32 {
    layer.medium.specular.ior.max(1.0) / above
}

pub fn generate_wgsl(
    plan: &Plan,
    textures: &[TextureInfo],
    blend: BlendMode,
    constants: Constants,
) -> Result<Generated, CompileError> {
    let material = &plan.material;
    let params = (constants == Constants::Uniform).then(Vec::new);
    let mut s = Samples { material, textures, slots: Vec::new(), reads: Vec::new(), params, uv_sets: Default::default() };
    let mut features = Features { refraction: blend == BlendMode::Refraction, ..plan.features.with_layers(&plan.layers) };
    if material.layers.is_empty() {
        return Err(s.error("has no layers".into()));
    }
    let named = |e: CompileError| match e {
        CompileError::Material { material: m, message } if m.is_empty() => {
            CompileError::Material { material: material.name.clone(), message }
        }
        other => other,
    };

    // Body first: it decides which textures are sampled. `v{i}` is the view direction
    // layer i sees: bent by the layers above that refract.
    let mut body = String::new();
    let last = material.layers.len() - 1;
    let mut above = 1.0f32;
    let mut view = "v".to_string();
    let mut views = Vec::new();
    // (layer, eta) of each interface that bends what lies below it.
    let mut bends: Vec<Option<f32>> = Vec::new();
    // Per layer, the inputs whose value is a literal: written into that layer's
    // functions instead of passed (constant folding across the call).
    let mut literals: Vec<Vec<(String, String)>> = Vec::new();
    // The top layer's shading normal, for the AOV pass.
    let mut top_normal = String::new();
    for (i, (layer, lf)) in material.layers.iter().zip(&plan.layers).enumerate() {
        let (statements, normal) =
            layer_inputs(i, layer, i == last, material, lf, features.vertex_color, &mut s).map_err(named)?;
        if i == 0 {
            top_normal = normal;
        }
        if features.inline_inputs {
            let (assignments, folded) = split_literals(i, &statements);
            body += &assignments;
            literals.push(folded);
        } else {
            body += &statements;
            literals.push(Vec::new());
        }
        let blur_in = if i == 0 { "0.0".to_string() } else { format!("b{}", i - 1) };
        let _ = writeln!(body, "    let s{i} = prepare_layer_{i}(l{i}, {view}, {blur_in});");
        if lf.blur {
            let _ = writeln!(body, "    let b{i} = layer_blur_{i}(l{i}, {blur_in});");
        } else {
            let _ = writeln!(body, "    let b{i} = {blur_in};");
        }
        views.push(view.clone());
        let e = eta(layer, above);
        // A layer that covers nothing (constant density 0) bends nothing either.
        let covers = !matches!(layer.macro_.density, Param::Constant(d) if d <= 0.0);
        let bend = (lf.refraction && covers && i != last && e != 1.0).then_some(e);
        if let Some(e) = bend {
            let _ = writeln!(body, "    let v{} = refract_into({view}, s{i}.n, {});", i + 1, s.num(e).map_err(named)?);
            view = format!("v{}", i + 1);
            above = layer.medium.specular.ior.max(1.0);
        }
        bends.push(bend);
    }
    // The image-based pass, outermost layer first.
    for i in 0..material.layers.len() {
        let _ = writeln!(body, "    let i{i} = ibl_layer_{i}(s{i}, v, occlusion);");
        if i == 0 {
            let _ = writeln!(body, "    var color = i0.radiance;\n    var throughput = i0.transmission;");
        } else {
            let _ = writeln!(body, "    color += throughput * i{i}.radiance;");
            // An opaque material's output ignores what its substrate passes.
            if i != last || blend != BlendMode::Opaque {
                let _ = writeln!(body, "    throughput *= i{i}.transmission;");
            }
        }
    }
    // Inlining that found no literal input wrote nothing into the layer functions.
    features.inline_inputs &= literals.iter().any(|l| !l.is_empty());
    // The direct pass: loop over lights, loop over layers.
    if features.lights {
        let _ = writeln!(body, "    for (var li = 0u; li < min(frame.light_count.x, MAX_LIGHTS); li++) {{");
        let _ = writeln!(body, "        var light = light_sample(li, in.world_pos);");
        if features.shadows {
            let _ = writeln!(body, "        light.radiance *= shadow_visibility(li, in.world_pos, in.normal);");
        }
        let _ = writeln!(body, "        var t = Transmission(1.0);");
        for i in 0..material.layers.len() {
            let _ = writeln!(body, "        let d{i} = direct_layer_{i}(s{i}, {}, light);", views[i]);
            let _ = writeln!(body, "        color += t * d{i}.radiance;");
            if i != last {
                let _ = writeln!(body, "        t *= d{i}.transmission;");
            }
            if let Some(e) = bends[i] {
                let _ = writeln!(body, "        light = refract_light(light, s{i}.n, {});", s.num(e).map_err(named)?);
            }
        }
        let _ = writeln!(body, "    }}");
    }
    let emission = s.color(&material.emission).map_err(named)?;
    let occlusion = match &material.occlusion {
        None => "1.0".to_string(),
        Some(b) => {
            let t = s.read(b).map_err(named)?;
            format!("1.0 + {} * ({t}.r - 1.0)", s.num(b.factor).map_err(named)?)
        }
    };
    let mask = match material.alpha {
        AlphaMode::Mask { cutoff } => {
            let substrate = &material.layers[last];
            let mut density = s.scalar(&substrate.macro_.density).map_err(named)?;
            if features.vertex_color {
                density = format!("{density} * in.color.a");
            }
            format!("    if {density} < {} {{\n        discard;\n    }}\n", s.num(cutoff).map_err(named)?)
        }
        AlphaMode::Opaque | AlphaMode::Blend => String::new(),
    };
    let (output_type, output) = match blend {
        BlendMode::Opaque => ("@location(0) vec4f", "vec4f(color, 1.0)".to_string()),
        // Premultiplied: the blend adds `color` and keeps (1 - alpha) of what lies behind.
        BlendMode::PremultipliedAlpha => {
            ("@location(0) vec4f", "vec4f(color, 1.0 - transmission_mean(throughput))".to_string())
        }
        // The blend adds `color` and multiplies what lies behind by `throughput`.
        // Alpha: coverage over what lies behind (1 - mean transmittance, blended with it).
        BlendMode::DualSource => (
            "FragmentOut",
            "FragmentOut(vec4f(color, 1.0 - transmission_mean(throughput)), vec4f(vec3f(throughput), transmission_mean(throughput)))"
                .to_string(),
        ),
        // What lies behind comes refracted from the copy of the opaque scene.
        BlendMode::Refraction => ("@location(0) vec4f", "vec4f(color, 1.0)".to_string()),
    };
    let refraction = if blend == BlendMode::Refraction {
        let substrate = &material.layers[last];
        let ior = substrate.medium.specular.ior.max(1.0);
        // KHR_materials_dispersion: the three channels refract with IORs spread by
        // (ior - 1) * 0.025 * dispersion around the base IOR.
        let spread = (ior - 1.0) * 0.025 * substrate.medium.dispersion.max(0.0);
        // The substrate's own scattering blurs what it refracts.
        let roughness = if plan.layers[last].blur {
            format!(
                "min(s{last}.roughness + b{last} - {}, 1.0)",
                if last == 0 { "0.0".to_string() } else { format!("b{}", last - 1) }
            )
        } else {
            format!("s{last}.roughness")
        };
        format!(
            "    color += throughput * refracted_background(in.world_pos, s{last}.n, v, vec3f({}, {}, {}), {roughness}, {});\n",
            s.num(ior - spread).map_err(named)?,
            s.num(ior).map_err(named)?,
            s.num(ior + spread).map_err(named)?,
            if spread > 0.0 { "true" } else { "false" }
        )
    } else {
        String::new()
    };
    // The body and the refracted background read all the textures there are.
    features.uv_sets = s.uv_sets;
    let prelude = specialise(&PRELUDE, &features).map_err(|message| s.error(format!("prelude: {message}")))?;
    let mut w = String::with_capacity(prelude.len() + 4096);
    let mut layer_functions = String::new();
    for (i, lf) in plan.layers.iter().enumerate() {
        let mut code = specialise(LAYER_TEMPLATE, &features.for_layer(lf))
            .map_err(|message| s.error(format!("layer template: {message}")))?;
        for (field, value) in &literals[i] {
            code = substitute_field(&code, field, value);
        }
        let _ = writeln!(layer_functions, "// ---- layer {i} ----");
        layer_functions.push_str(&code.replace("_L(", &format!("_{i}(")));
    }
    if blend == BlendMode::DualSource {
        // An `enable` must come before every declaration.
        w.push_str("enable dual_source_blending;\n\n");
    }
    w.push_str(&prelude);
    w.push_str(&layer_functions);
    // A shared variant's text must not depend on which material it was made from.
    if s.params.is_none() {
        let _ = writeln!(w, "\n// ---- generated for material `{}` ----", material.name.replace('\n', " "));
    } else {
        let _ = writeln!(w, "\n// ---- generated for a variant shared by materials that differ only in values ----");
    }
    // The material group as `interface::material` lays it out.
    for (slot, _) in s.slots.iter().enumerate() {
        interface::declare_material_texture(&mut w, slot, &format!("t{slot}"), &format!("s{slot}"));
    }
    if features.thin_film {
        // After the material's own textures: see `CompiledMaterial::thin_film_ior`.
        interface::declare_material_texture(&mut w, s.slots.len(), "thin_film_lut", "thin_film_sampler");
    }
    let params = s.params.take().unwrap_or_default();
    if !params.is_empty() {
        // After the textures and the LUT: see `CompiledMaterial::material_bindings`.
        w.push_str(&interface::material::params_wgsl(params.len(), s.slots.len() + usize::from(features.thin_film)));
    }
    if blend == BlendMode::DualSource {
        let _ = writeln!(
            w,
            "\nstruct FragmentOut {{\n    @location(0) @blend_src(0) color: vec4f,\n    @location(0) @blend_src(1) transmittance: vec4f,\n}}"
        );
    }
    // What both entry points start with: the frame, the textures, the alpha mask.
    let mut prologue = String::new();
    let _ = writeln!(prologue, "    let v = normalize(frame.camera_pos.xyz - in.world_pos);");
    if features.tangents {
        let _ = writeln!(prologue, "    let tangent = in.tangent;");
    }
    if material.double_sided {
        let _ = writeln!(prologue, "    let n = select(-1.0, 1.0, front) * normalize(in.normal);");
    } else {
        let _ = writeln!(prologue, "    let n = normalize(in.normal);");
    }
    for (i, (slot, uv)) in s.reads.iter().enumerate() {
        let _ = writeln!(prologue, "    let tex{i} = textureSample(t{slot}, s{slot}, {uv});");
    }
    prologue.push_str(&mask);
    let _ = writeln!(w, "\n@fragment\nfn fs_main(in: VertexOut, @builtin(front_facing) front: bool) -> {output_type} {{");
    w.push_str(&prologue);
    let _ = writeln!(w, "    let occlusion = {occlusion};");
    w.push_str(&body);
    w.push_str(&refraction);
    let _ = writeln!(w, "    color += {emission};");
    let _ = writeln!(w, "    return {output};\n}}");
    if features.aovs {
        let _ = writeln!(w, "\n@fragment\nfn aov_fs(in: VertexOut, @builtin(front_facing) front: bool) -> Aov {{");
        w.push_str(&prologue);
        let _ = writeln!(w, "    return aov_of(in.world_pos, {top_normal});\n}}");
    }
    Ok(Generated { wgsl: w, textures: s.slots, features, params })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn literals_are_numbers_vectors_and_constant_built_ins() {
        assert!(is_literal("0.5"));
        assert!(is_literal("clamp(1e-5, 0.0, 1.0)"));
        assert!(is_literal("vec3f(0.04, 0.04, 0.04)"));
        assert!(!is_literal("params.v[3].x"));
        assert!(!is_literal("(tex0.g * 1.0)"));
        assert!(!is_literal("n"));
    }

    #[test]
    fn fields_are_substituted_as_whole_words() {
        let code = "a = l.diffuse_transmission; b = l.diffuse_transmission_color; c = ll.diffuse_transmission;";
        assert_eq!(
            substitute_field(code, "diffuse_transmission", "0.0"),
            "a = (0.0); b = l.diffuse_transmission_color; c = ll.diffuse_transmission;"
        );
    }
}
