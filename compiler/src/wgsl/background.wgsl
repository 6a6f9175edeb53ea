// The environment behind the scene, drawn first as a full-screen triangle.
// Appended to the material prelude (`interface::background_wgsl`), whose Frame and
// environment bindings it reads.

// Mip of the pre-filtered environment drawn: 1, slightly blurred so the backdrop does
// not compete with the asset; 0, the environment itself (Background::Environment).
override BACKGROUND_LOD: f32 = 1.0;

struct BackgroundOut {
    @builtin(position) clip: vec4f,
    @location(0) ndc: vec2f,
}

@vertex
fn bg_vs(@builtin(vertex_index) i: u32) -> BackgroundOut {
    let p = vec2f(f32((i << 1u) & 2u), f32(i & 2u)) * 2.0 - 1.0;
    var out: BackgroundOut;
    // Depth 1 (the far plane): anything drawn later covers it.
    out.clip = vec4f(p, 1.0, 1.0);
    out.ndc = p;
    return out;
}

@fragment
fn bg_fs(in: BackgroundOut) -> @location(0) vec4f {
    let far = frame.inv_view_proj * vec4f(in.ndc, 1.0, 1.0);
    let d = normalize(far.xyz / far.w - frame.camera_pos.xyz);
    let c = textureSampleLevel(env_specular, env_sampler, dir_to_equirect(d), BACKGROUND_LOD).rgb * frame.env.y;
    return vec4f(c, 1.0);
}
