// Lacquer material shader prelude: the interface every generated material shares with
// the renderer (bind groups 0 and 1, vertex layout) and the lighting model's functions.
// The generated part after it declares group 2 (the material's textures) and the
// fragment entry point. Lines between `// #if FEATURE` and `// #endif` are kept only
// for materials that use FEATURE (see `features.rs`).

struct Frame {
    view_proj: mat4x4f,
    inv_view_proj: mat4x4f,
    camera_pos: vec4f,
    // xyz: direction towards the light; w: unused.
    light_dir: vec4f,
    // rgb: radiance scale of the directional light.
    light_color: vec4f,
    // x: number of pre-filtered specular mips; y: environment intensity.
    env: vec4f,
}

struct Object {
    model: mat4x4f,
    // Inverse transpose of the model matrix's upper 3x3 (as columns of a 4x4).
    normal_matrix: mat4x4f,
}

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var env_specular: texture_2d<f32>;
@group(0) @binding(2) var env_irradiance: texture_2d<f32>;
@group(0) @binding(3) var dfg_lut: texture_2d<f32>;
@group(0) @binding(4) var clamp_sampler: sampler;
@group(0) @binding(5) var env_sampler: sampler;
@group(1) @binding(0) var<uniform> object: Object;

struct VertexIn {
    @location(0) position: vec3f,
    @location(1) normal: vec3f,
    @location(2) uv0: vec2f,
    @location(3) uv1: vec2f,
    @location(4) tangent: vec4f,
}

struct VertexOut {
    @builtin(position) clip: vec4f,
    @location(0) world_pos: vec3f,
    @location(1) normal: vec3f,
    @location(2) uv0: vec2f,
    @location(3) uv1: vec2f,
    @location(4) tangent: vec4f,
}

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    let world = object.model * vec4f(v.position, 1.0);
    out.clip = frame.view_proj * world;
    out.world_pos = world.xyz;
    out.normal = (object.normal_matrix * vec4f(v.normal, 0.0)).xyz;
    out.uv0 = v.uv0;
    out.uv1 = v.uv1;
    out.tangent = vec4f((object.model * vec4f(v.tangent.xyz, 0.0)).xyz, v.tangent.w);
    return out;
}

const PI: f32 = 3.14159265358979;
// Below this the GGX lobe is a delta that float math cannot evaluate; the
// smallest roughness the renderer shades (alpha = 1e-3).
const MIN_ROUGHNESS: f32 = 0.03;
// Cosines are clamped to this so that 1 / (N.V) stays finite at grazing angles.
const MIN_COSINE: f32 = 1e-4;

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
}

// What a layer returns to the path: light it sends towards the eye, split into the
// image-based and the direct part because their paths through the layers above absorb
// differently, and how much of what lies under it still reaches the eye on each path.
struct LayerResult {
    ibl: vec3f,
    direct: vec3f,
    transmission_ibl: vec3f,
    transmission_direct: vec3f,
    // Roughness the layers below are seen through: the blur above plus this medium's
    // scattering over its thickness.
    blur: f32,
}

fn dir_to_equirect(d: vec3f) -> vec2f {
    let u = atan2(d.x, -d.z) * (0.5 / PI) + 0.5;
    let v = acos(clamp(d.y, -1.0, 1.0)) / PI;
    return vec2f(u, v);
}

fn f0_from_ior(ior: f32) -> f32 {
    let r = (ior - 1.0) / (ior + 1.0);
    return r * r;
}

fn fresnel_schlick(f0: vec3f, cos_theta: f32) -> vec3f {
    let m = 1.0 - clamp(cos_theta, 0.0, 1.0);
    let m2 = m * m;
    return f0 + (vec3f(1.0) - f0) * (m2 * m2 * m);
}

fn d_ggx(n_dot_h: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    let d = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
    return a2 / (PI * d * d);
}

// Height-correlated Smith visibility V = G / (4 N.L N.V).
fn v_smith_ggx(n_dot_v: f32, n_dot_l: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    let gv = n_dot_l * sqrt(n_dot_v * n_dot_v * (1.0 - a2) + a2);
    let gl = n_dot_v * sqrt(n_dot_l * n_dot_l * (1.0 - a2) + a2);
    return 0.5 / max(gv + gl, 1e-6);
}

// The talk's geometric opacity: the inverse of Smith-Schlick shadowing lerps the
// layer's density towards 1 as the view grazes a thick layer. t = 0: opacity = density.
fn geometric_opacity(n_dot_v: f32, density: f32, thickness: f32) -> f32 {
    let t = clamp(thickness, 0.0, 1.0);
    let x = n_dot_v;
    let g = 1.0 - x / max(x * (1.0 - t) + t, MIN_COSINE);
    return mix(density, 1.0, g);
}

// #if SHEEN
// Charlie sheen distribution (Estevez and Kulla 2017), as KHR_materials_sheen.
fn d_charlie(sheen_roughness: f32, n_dot_h: f32) -> f32 {
    let inv_alpha = 1.0 / max(sheen_roughness * sheen_roughness, 1e-3);
    let sin2 = max(1.0 - n_dot_h * n_dot_h, 0.0078125);
    return (2.0 + inv_alpha) * pow(sin2, inv_alpha * 0.5) / (2.0 * PI);
}

// Neubelt and Pettineo's visibility for cloth.
fn v_neubelt(n_dot_v: f32, n_dot_l: f32) -> f32 {
    return clamp(1.0 / (4.0 * (n_dot_l + n_dot_v - n_dot_l * n_dot_v)), 0.0, 1.0);
}
// #endif

// The talk's DirectAbsorption: Beer-Lambert along the view and the light path through
// a layer of thickness d, the denominator clamped so grazing angles stay finite.
fn direct_absorption(n_dot_v: f32, n_dot_l: f32, sigma: vec3f, d: f32) -> vec3f {
    let denom = max(n_dot_l * n_dot_v, 0.001);
    return exp(-sigma * (d * ((n_dot_l + n_dot_v) / denom)));
}

// One layer of the path: GGX specular (split-sum IBL + the directional light, with
// multiple-scattering compensation) and Lambert diffuse of what the interface passes.
// `blur` widens the lobes of a layer seen through scattering media above it.
fn shade_layer(l: LayerInputs, v: vec3f, occlusion: f32, blur: f32) -> LayerResult {
    let n = l.normal;
    let n_dot_v = max(dot(n, v), MIN_COSINE);
    let roughness = clamp(l.roughness + blur, MIN_ROUGHNESS, 1.0);
    let alpha = roughness * roughness;
    let f0 = mix(l.f0_dielectric, l.albedo, l.metalness);
    let diffuse_albedo = l.albedo * (1.0 - l.metalness) * (1.0 - l.transmittance);

    // Split-sum DFG: E(v) = F0 * A + B; energy lost to single scattering comes back
    // as F0-tinted multiple scattering (Fdez-Aguera 2019).
    let dfg = textureSampleLevel(dfg_lut, clamp_sampler, vec2f(n_dot_v, roughness), 0.0).xy;
    let energy = vec3f(1.0) + f0 * (1.0 / max(dfg.x + dfg.y, 1e-3) - 1.0);
    // Directional albedo of the whole specular lobe; what it does not reflect is what
    // the diffuse and the layers below can use, so no layer gains energy.
    let e_spec = min((f0 * dfg.x + vec3f(dfg.y)) * energy, vec3f(1.0));

    let r = reflect(-v, n);
    let mip = roughness * (frame.env.x - 1.0);
    let prefiltered = textureSampleLevel(env_specular, env_sampler, dir_to_equirect(r), mip).rgb;
    let irradiance = textureSampleLevel(env_irradiance, env_sampler, dir_to_equirect(n), 0.0).rgb;
    var ibl = (prefiltered * e_spec + diffuse_albedo * (vec3f(1.0) - e_spec) * irradiance)
        * (frame.env.y * occlusion);
// #if SHEEN
    // The sheen lobe sits on top of the layer's other lobes and takes its directional
    // albedo (DFG LUT channel b) from them, as KHR_materials_sheen's albedo scaling.
    let sheen_roughness = clamp(l.sheen_roughness, MIN_ROUGHNESS, 1.0);
    let e_sheen = textureSampleLevel(dfg_lut, clamp_sampler, vec2f(n_dot_v, sheen_roughness), 0.0).z;
    let sheen_scale = 1.0 - max(l.sheen_color.r, max(l.sheen_color.g, l.sheen_color.b)) * e_sheen;
    ibl = ibl * sheen_scale + l.sheen_color * e_sheen * irradiance * (frame.env.y * occlusion);
// #endif

    let ld = frame.light_dir.xyz;
    let n_dot_l = dot(n, ld);
    let thickness = max(l.thickness, 0.0);
    var direct = vec3f(0.0);
    if n_dot_l > 0.0 {
        let h = normalize(v + ld);
        let n_dot_h = max(dot(n, h), 0.0);
        let f = fresnel_schlick(f0, max(dot(v, h), 0.0));
        let spec = f * (d_ggx(n_dot_h, alpha) * v_smith_ggx(n_dot_v, n_dot_l, alpha)) * energy;
        let diff = diffuse_albedo * (vec3f(1.0) - f) / PI;
        direct = (spec + diff) * frame.light_color.rgb * n_dot_l;
// #if SHEEN
        let sheen = l.sheen_color * (d_charlie(sheen_roughness, n_dot_h) * v_neubelt(n_dot_v, n_dot_l));
        direct = direct * sheen_scale + sheen * frame.light_color.rgb * n_dot_l;
// #endif
    }

    let opacity = geometric_opacity(n_dot_v, l.density, l.thickness);
    // Light that passes the interface crosses the medium twice: the image-based path
    // re-uses the view path's absorption for the way in (the talk's optimisation).
    var passed = opacity * (vec3f(1.0) - e_spec) * l.transmittance;
// #if SHEEN
    passed *= sheen_scale;
// #endif
    var out: LayerResult;
    out.ibl = ibl * opacity;
    out.direct = direct * opacity;
    out.transmission_ibl = vec3f(1.0 - opacity) + passed * direct_absorption(n_dot_v, n_dot_v, l.absorption, thickness);
    out.transmission_direct =
        vec3f(1.0 - opacity) + passed * direct_absorption(n_dot_v, max(n_dot_l, MIN_COSINE), l.absorption, thickness);
    out.blur = blur + max(l.scattering, 0.0) * thickness;
    return out;
}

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
