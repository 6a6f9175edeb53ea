// The BRDF terms shared by the material shaders (the prelude) and the renderer's
// precomputation (the DFG and sheen LUTs integrate exactly what the shading evaluates).

const PI: f32 = 3.14159265358979;

fn dir_to_equirect(d: vec3f) -> vec2f {
    let u = atan2(d.x, -d.z) * (0.5 / PI) + 0.5;
    let v = acos(clamp(d.y, -1.0, 1.0)) / PI;
    return vec2f(u, v);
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
