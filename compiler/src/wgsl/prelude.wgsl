// Lacquer material shader prelude: the vertex stage and the lighting model's functions.
// It follows the shader interface's declarations (bind groups 0 and 2, the uniform
// structs, the vertex and instance inputs: `interface::declarations`, generated from the
// Rust types the renderer fills). The generated part after it declares group 1 (the
// material's textures) and the fragment entry point. Lines between `// #if FEATURE` and
// `// #endif` are kept only for materials that use FEATURE (see `features.rs`).

struct VertexOut {
    @builtin(position) clip: vec4f,
    @location(0) world_pos: vec3f,
    @location(1) normal: vec3f,
// #if UV0
    @location(2) uv0: vec2f,
// #endif
// #if UV1
    @location(3) uv1: vec2f,
// #endif
// #if TANGENTS
    @location(4) tangent: vec4f,
// #endif
// #if UV2
    @location(5) uv2: vec2f,
// #endif
// #if UV3
    @location(6) uv3: vec2f,
// #endif
// #if VERTEX_COLOR
    @location(7) color: vec4f,
// #endif
}

@vertex
fn vs_main(v: VertexIn, o: ObjectIn) -> VertexOut {
    var out: VertexOut;
    let model = mat4x4f(o.model_0, o.model_1, o.model_2, o.model_3);
    let world = model * vec4f(v.position, 1.0);
    out.clip = frame.view_proj * world;
    out.world_pos = world.xyz;
    out.normal = mat3x3f(o.normal_0, o.normal_1, o.normal_2) * v.normal;
// #if UV0
    out.uv0 = v.uv0;
// #endif
// #if UV1
    out.uv1 = v.uv1;
// #endif
// #if TANGENTS
    out.tangent = vec4f((model * vec4f(v.tangent.xyz, 0.0)).xyz, v.tangent.w);
// #endif
// #if UV2
    out.uv2 = v.uv2;
// #endif
// #if UV3
    out.uv3 = v.uv3;
// #endif
// #if VERTEX_COLOR
    out.color = v.color;
// #endif
    return out;
}

// Below this the GGX lobe is a delta that float math cannot evaluate; the
// smallest roughness the renderer shades (alpha = 1e-3).
const MIN_ROUGHNESS: f32 = 0.03;
// Cosines are clamped to this so that 1 / (N.V) stays finite at grazing angles.
const MIN_COSINE: f32 = 1e-4;

// What a layer passes to the layers below: RGB, or one channel when every layer's
// transmission is grey (the talk's "single channel transmission").
// #if RGB_TRANSMISSION
alias Transmission = vec3f;
fn transmission_of(c: vec3f) -> Transmission {
    return c;
}
fn transmission_mean(t: Transmission) -> f32 {
    return dot(t, vec3f(1.0 / 3.0));
}
// #endif
// #if !RGB_TRANSMISSION
alias Transmission = f32;
fn transmission_of(c: vec3f) -> Transmission {
    return c.g;
}
fn transmission_mean(t: Transmission) -> f32 {
    return t;
}
// #endif

// Values a layer's parameters take at this fragment.
struct LayerInputs {
    normal: vec3f,
    roughness: f32,
    density: f32,
    thickness: f32,
    albedo: vec3f,
    metalness: f32,
    // Dielectric F0 before metalness (from IOR, specular colour and strength).
    f0_dielectric: vec3f,
    transmittance: f32,
    // Beer-Lambert absorption coefficient per scene unit (0: clear).
    absorption: vec3f,
    // Lobe widening per scene unit travelled in the medium (roughness units).
    scattering: f32,
// #if SHEEN
    sheen_color: vec3f,
    sheen_roughness: f32,
// #endif
// #if ANISOTROPY
    anisotropy_strength: f32,
    // World-space direction of the stretched highlight (KHR_materials_anisotropy).
    anisotropy_direction: vec3f,
// #endif
// #if THIN_FILM
    thin_film_intensity: f32,
    // Nanometres.
    thin_film_thickness: f32,
// #endif
// #if DIFFUSE_TRANSMISSION
    diffuse_transmission: f32,
    diffuse_transmission_color: vec3f,
// #endif
}

// A layer of the path, prepared once for the image-based and the direct pass.
struct LayerShading {
    n: vec3f,
    n_dot_v: f32,
    roughness: f32,
    alpha: f32,
    f0: vec3f,
    diffuse_albedo: vec3f,
    // Directional albedo of the whole specular lobe, and the share of it that the
    // multiple-scattering compensation adds (light scattered more than once between
    // the microfacets leaves spread out, not along the single-scattering lobe).
    e_spec: vec3f,
    e_multiple: vec3f,
    // The dielectric share's F0 and directional albedo: what the diffuse and the
    // layers below receive is what the dielectric interface passes (glTF's
    // mix(dielectric_brdf, metal_brdf, metallic); the metal share passes nothing).
    f0_dielectric: vec3f,
    e_dielectric: vec3f,
    opacity: f32,
    // What crosses the interface towards the layers below, before absorption.
    passed: Transmission,
    thickness: f32,
    absorption: Transmission,
// #if SHEEN
    sheen_color: vec3f,
    sheen_roughness: f32,
    e_sheen: f32,
    // What the sheen lobe leaves to the layer's other lobes.
    sheen_scale: f32,
// #endif
// #if THIN_FILM
    thin_film_intensity: f32,
    thin_film_thickness: f32,
// #endif
// #if DIFFUSE_TRANSMISSION
    // KHR_materials_diffuse_transmission: this share of the diffuse lobe is a
    // Lambertian BTDF, lit from behind the surface and tinted.
    diffuse_transmission: f32,
    diffuse_transmission_color: vec3f,
// #endif
// #if ANISOTROPY
    anisotropy: f32,
    at: f32,
    ab: f32,
    aniso_t: vec3f,
    aniso_b: vec3f,
// #endif
}

// Light a layer sends towards the eye, and how much of what lies under it still
// reaches the eye on the same path.
struct Contribution {
    radiance: vec3f,
    transmission: Transmission,
}

// Where a punctual light's light arrives from, and how much arrives.
struct LightSample {
    l: vec3f,
    radiance: vec3f,
}





// The talk's geometric opacity: the inverse of Smith-Schlick shadowing lerps the
// layer's density towards 1 as the view grazes a thick layer. t = 0: opacity = density.
fn geometric_opacity(n_dot_v: f32, density: f32, thickness: f32) -> f32 {
    let t = clamp(thickness, 0.0, 1.0);
    let x = n_dot_v;
    let g = 1.0 - x / max(x * (1.0 - t) + t, MIN_COSINE);
    return mix(density, 1.0, g);
}


// #if ANISOTROPY
// Anisotropic GGX (Burley 2012), as KHR_materials_anisotropy.
fn d_ggx_anisotropic(n_dot_h: f32, t_dot_h: f32, b_dot_h: f32, at: f32, ab: f32) -> f32 {
    let a2 = at * ab;
    let f = vec3f(ab * t_dot_h, at * b_dot_h, a2 * n_dot_h);
    let w2 = a2 / max(dot(f, f), 1e-12);
    return a2 * w2 * w2 / PI;
}

fn v_smith_ggx_anisotropic(s: LayerShading, t_dot_v: f32, b_dot_v: f32, t_dot_l: f32, b_dot_l: f32, n_dot_l: f32) -> f32 {
    let gv = n_dot_l * length(vec3f(s.at * t_dot_v, s.ab * b_dot_v, s.n_dot_v));
    let gl = s.n_dot_v * length(vec3f(s.at * t_dot_l, s.ab * b_dot_l, n_dot_l));
    return clamp(0.5 / max(gv + gl, 1e-6), 0.0, 1e4);
}

// The anisotropy direction in world space from the tangent frame and a tangent-space
// direction; a mesh without tangents gets an arbitrary frame around the normal.
fn anisotropy_direction(n: vec3f, t: vec4f, d: vec2f) -> vec3f {
    var tangent = t.xyz - n * dot(n, t.xyz);
    if dot(tangent, tangent) < 1e-12 {
        let up = select(vec3f(0.0, 1.0, 0.0), vec3f(1.0, 0.0, 0.0), abs(n.y) > 0.99);
        tangent = cross(up, n);
    }
    tangent = normalize(tangent);
    let bitangent = cross(n, tangent) * select(1.0, -1.0, t.w < 0.0);
    return normalize(tangent * d.x + bitangent * d.y);
}
// #endif

// #if THIN_FILM
// The talk's ApplyThinFilm: the LUT (thickness, cos theta) holds the film's colour minus
// Schlick Fresnel of a reference substrate, plus 0.5; the offset is scaled by
// 4 F0 (1 - F0) and the intensity. `thin_film_lut` is bound in the material's group.
// Equal to thin_film::THICKNESS_MAX_NM (a test checks).
const THIN_FILM_MAX_NM: f32 = 2000.0;
fn apply_thin_film(fresnel: vec3f, cos_theta: f32, thickness_nm: f32, intensity: f32, f0: vec3f) -> vec3f {
    let uv = vec2f(thickness_nm / THIN_FILM_MAX_NM, clamp(cos_theta, 0.0, 1.0));
    let offset = textureSampleLevel(thin_film_lut, thin_film_sampler, uv, 0.0).rgb - vec3f(0.5);
    return clamp(offset * (intensity * 4.0) * f0 * (vec3f(1.0) - f0) + fresnel, vec3f(0.0), vec3f(1.0));
}
// #endif

// The talk's DirectAbsorption: Beer-Lambert along the view and the light path through
// a layer of thickness d, the denominator clamped so grazing angles stay finite.
fn direct_absorption(n_dot_v: f32, n_dot_l: f32, sigma: Transmission, d: f32) -> Transmission {
    let denom = max(n_dot_l * n_dot_v, 0.001);
    return exp(-sigma * (d * ((n_dot_l + n_dot_v) / denom)));
}


// Refraction between layers: a direction on the outside of an interface (towards
// the eye or the light) bent by Snell's law into the medium below it, of relative IOR
// `eta` (below over above). Under total internal reflection (eta < 1 past the critical
// angle) the direction is kept.
fn refract_into(d: vec3f, n: vec3f, eta: f32) -> vec3f {
    let t = refract(-d, n, 1.0 / eta);
    return select(-t, d, dot(t, t) < 1e-6);
}

// A light as the layers below an interface see it: its direction refracted, and its
// radiance scaled so that the irradiance it brings stays that of the outside angle (a
// parallel beam lights the same area above and below a flat interface).
// A light behind the interface reaches the layers below from behind (diffuse
// transmission), not through it: it passes unchanged.
fn refract_light(light: LightSample, n: vec3f, eta: f32) -> LightSample {
    if dot(n, light.l) <= 0.0 {
        return light;
    }
    var out: LightSample;
    out.l = refract_into(light.l, n, eta);
    out.radiance = light.radiance * (max(dot(n, light.l), 0.0) / max(dot(n, out.l), MIN_COSINE));
    return out;
}

// Light `i` at world position `p`: KHR_lights_punctual's inverse-square falloff with
// its range window, and the spot cone's smooth edge.
fn light_sample(i: u32, p: vec3f) -> LightSample {
    let light = frame.lights[i];
    var out: LightSample;
// #if !POSITIONAL_LIGHTS
    // The scene's lights are all directional.
    out.l = -light.direction.xyz;
    out.radiance = light.color.rgb;
    return out;
// #endif
// #if POSITIONAL_LIGHTS
    if light.direction.w == LIGHT_DIRECTIONAL {
        out.l = -light.direction.xyz;
        out.radiance = light.color.rgb;
        return out;
    }
    let to_light = light.position.xyz - p;
    let d2 = max(dot(to_light, to_light), 1e-8);
    out.l = to_light * inverseSqrt(d2);
    var attenuation = 1.0 / d2;
    if light.position.w > 0.0 {
        let ratio = sqrt(d2) / light.position.w;
        attenuation *= clamp(1.0 - ratio * ratio * ratio * ratio, 0.0, 1.0);
    }
    if light.direction.w == LIGHT_SPOT {
        let cd = dot(light.direction.xyz, -out.l);
        let a = clamp(cd * light.cone.x + light.cone.y, 0.0, 1.0);
        attenuation *= a * a;
    }
    out.radiance = light.color.rgb * attenuation;
    return out;
// #endif
}

// #if SHADOWS
// How much of light `i` reaches `p` past the shadow casters (1: all of it): its layer of
// the shadow map against p's depth, bilinearly compared (2x2 percentage-closer
// filtering). p moves towards the light, along its normal `n` turned to face the light
// and along the light, by one shadow-map texel each, so that a surface does not shadow
// itself; a light without a layer, and what lies outside its map, is not shadowed.
fn shadow_visibility(i: u32, p: vec3f, n: vec3f) -> f32 {
    let light = frame.lights[i];
    if light.cone.z < 0.0 {
        return 1.0;
    }
    var l = -light.direction.xyz;
    // A texel's width where p is: the map's width there over its texels.
    var texel = light.cone.w * frame.shadow.x;
// #if POSITIONAL_LIGHTS
    if light.direction.w != LIGHT_DIRECTIONAL {
        let to_light = light.position.xyz - p;
        let distance = length(to_light);
        l = to_light / max(distance, 1e-8);
        texel *= distance;
    }
// #endif
    let nn = normalize(n);
    let c = frame.shadow_views[u32(light.cone.z)].view_proj * vec4f(p + (nn * sign(dot(nn, l)) + l) * texel, 1.0);
    let ndc = c.xyz / c.w;
    let lit = textureSampleCompareLevel(shadow_map, shadow_sampler, ndc.xy * vec2f(0.5, -0.5) + vec2f(0.5), u32(light.cone.z), ndc.z);
    return select(lit, 1.0, any(abs(ndc.xy) > vec2f(1.0)) || ndc.z >= 1.0 || c.w <= 0.0);
}
// #endif

// #if AOVS
// What the AOV pass writes for the nearest surface.
struct Aov {
    // World-space shading normal; alpha 1 where a surface is hit.
    @location(0) normal: vec4f,
    // Distance from the camera along its view axis.
    @location(1) depth: f32,
}

fn aov_of(world_pos: vec3f, n: vec3f) -> Aov {
    var out: Aov;
    out.normal = vec4f(n, 1.0);
    // The view axis: the ray through the centre of the frame.
    let far = frame.inv_view_proj * vec4f(0.0, 0.0, 1.0, 1.0);
    let forward = normalize(far.xyz / far.w - frame.camera_pos.xyz);
    out.depth = dot(world_pos - frame.camera_pos.xyz, forward);
    return out;
}
// #endif

// #if REFRACTION

// Screen UV (y down) and clip w of a world position.
fn screen_uv(p: vec3f) -> vec3f {
    let c = frame.view_proj * vec4f(p, 1.0);
    let ndc = c.xy / max(c.w, 1e-6);
    return vec3f(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5, c.w);
}

// The talk's screen-space refraction: the refracted ray is projected as far as the
// opaque surface behind the fragment (depth-based ray projection), and the copy of the
// opaque scene is read there at the mip whose texels match the scattering lobe's
// footprint. With dispersion each channel refracts with its own IOR.
fn refracted_background(p: vec3f, n: vec3f, v: vec3f, iors: vec3f, roughness: f32, dispersive: bool) -> vec3f {
    let here = screen_uv(p);
    let size = vec2f(textureDimensions(scene_depth));
    let texel = clamp(vec2i(here.xy * size), vec2i(0), vec2i(size) - vec2i(1));
    let depth = textureLoad(scene_depth, texel, 0);
    let behind_h = frame.inv_view_proj * vec4f(here.x * 2.0 - 1.0, 1.0 - here.y * 2.0, depth, 1.0);
    let distance = min(length(behind_h.xyz / behind_h.w - p), 1e4);
    let alpha = roughness * roughness;
    var out = vec3f(0.0);
    let channels = select(1, 3, dispersive);
    for (var c = 0; c < channels; c++) {
        var d = refract(-v, n, 1.0 / max(iors[c], 1.0));
        // refract gives zero under total internal reflection: go straight on.
        if dot(d, d) < 1e-6 {
            d = -v;
        }
        let hit = screen_uv(p + d * distance);
        var lod = 0.0;
// #if BLURRY_REFRACTION
        let footprint = alpha * distance * frame.viewport.y * 0.5 * frame.viewport.w / max(hit.z, 1e-4);
        lod = clamp(log2(max(footprint, 1.0)), 0.0, frame.viewport.z - 1.0);
// #endif
        let sample = textureSampleLevel(scene_copy, scene_sampler, clamp(hit.xy, vec2f(0.0), vec2f(1.0)), lod).rgb;
        if dispersive {
            out[c] = sample[c];
        } else {
            out = sample;
        }
    }
    return out;
}
// #endif

// Tangent-space normal from a normal map sample (already in [-1, 1]) and the
// interpolated frame.
fn perturb_normal(n: vec3f, t: vec4f, ts: vec3f, scale: f32) -> vec3f {
    let t_ortho = t.xyz - n * dot(n, t.xyz);
    // A mesh without usable tangents keeps its geometric normal.
    if dot(t_ortho, t_ortho) < 1e-12 {
        return n;
    }
    let tangent = normalize(t_ortho);
    let bitangent = cross(n, tangent) * select(1.0, -1.0, t.w < 0.0);
    let m = vec3f(ts.xy * scale, ts.z);
    return normalize(tangent * m.x + bitangent * m.y + n * m.z);
}

// KHR_texture_transform: scale, rotate, then offset.
fn uv_transform(uv: vec2f, offset: vec2f, rotation: f32, scale: vec2f) -> vec2f {
    let c = cos(rotation);
    let s = sin(rotation);
    let m = mat2x2f(vec2f(c, -s), vec2f(s, c));
    return m * (uv * scale) + offset;
}
