// Image-based lighting precomputation, run once per environment: the source mip chain,
// GGX pre-filtered specular mips, diffuse irradiance and the split-sum DFG LUT. Every
// output is an equirectangular (or LUT) rgba16float. The built-in studio is an image made
// on the CPU (lacquer_schema::environment), uploaded like any other source.
// `interface::kernels::wgsl` puts the kernels' group and `KernelParams` (generated from
// the interface) and the BRDF terms (d_ggx, v_smith_ggx, d_charlie, ...: brdf.wgsl)
// before it.

fn equirect_to_dir(uv: vec2f) -> vec3f {
    let phi = (uv.x - 0.5) * 2.0 * PI;
    let theta = uv.y * PI;
    return vec3f(sin(theta) * sin(phi), cos(theta), -sin(theta) * cos(phi));
}


fn texel_uv(id: vec2u) -> vec2f {
    let size = textureDimensions(dst);
    return (vec2f(id) + 0.5) / vec2f(size);
}

fn hammersley(i: u32, n: u32) -> vec2f {
    return vec2f(f32(i) / f32(n), f32(reverseBits(i)) * 2.3283064365386963e-10);
}

fn tangent_frame(n: vec3f) -> mat3x3f {
    let up = select(vec3f(1.0, 0.0, 0.0), vec3f(0.0, 0.0, 1.0), abs(n.z) < 0.999);
    let t = normalize(cross(up, n));
    return mat3x3f(t, cross(n, t), n);
}

fn importance_sample_ggx(xi: vec2f, alpha: f32) -> vec3f {
    let phi = 2.0 * PI * xi.x;
    let cos_theta = sqrt((1.0 - xi.y) / (1.0 + (alpha * alpha - 1.0) * xi.y));
    let sin_theta = sqrt(max(1.0 - cos_theta * cos_theta, 0.0));
    return vec3f(sin_theta * cos(phi), sin_theta * sin(phi), cos_theta);
}


// One level of the source chain: a 2x2 box of the level above.
@compute @workgroup_size(8, 8)
fn downsample(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(dst);
    if id.x >= size.x || id.y >= size.y {
        return;
    }
    let s = vec2i(id.xy) * 2;
    let c = textureLoad(src, s, 0) + textureLoad(src, s + vec2i(1, 0), 0) + textureLoad(src, s + vec2i(0, 1), 0)
        + textureLoad(src, s + vec2i(1, 1), 0);
    textureStore(dst, id.xy, c * 0.25);
}

// GGX pre-filtered radiance with N = V = R (split sum), filtered importance sampling:
// each sample reads the source mip whose texel matches the sample's solid angle.
@compute @workgroup_size(8, 8)
fn prefilter(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(dst);
    if id.x >= size.x || id.y >= size.y {
        return;
    }
    let n = equirect_to_dir(texel_uv(id.xy));
    let alpha = max(params.p.x * params.p.x, 1e-3);
    let count = u32(params.p.y);
    let src_w = params.p.w;
    let texel_solid_angle = 4.0 * PI / (src_w * src_w * 0.5);
    let frame = tangent_frame(n);
    var sum = vec3f(0.0);
    var weight = 0.0;
    for (var i = 0u; i < count; i++) {
        let h = frame * importance_sample_ggx(hammersley(i, count), alpha);
        let l = 2.0 * dot(n, h) * h - n;
        let n_dot_l = dot(n, l);
        if n_dot_l > 0.0 {
            let n_dot_h = max(dot(n, h), 0.0);
            let pdf = d_ggx(n_dot_h, alpha) * 0.25;
            let sample_solid_angle = 1.0 / (f32(count) * pdf + 1e-6);
            let lod = clamp(0.5 * log2(sample_solid_angle / texel_solid_angle) + 1.0, 0.0, params.p.z - 1.0);
            sum += textureSampleLevel(src, src_sampler, dir_to_equirect(l), lod).rgb * n_dot_l;
            weight += n_dot_l;
        }
    }
    textureStore(dst, id.xy, vec4f(sum / max(weight, 1e-6), 1.0));
}

// Diffuse irradiance / PI (cosine-weighted mean radiance), from a low source mip.
@compute @workgroup_size(8, 8)
fn irradiance(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(dst);
    if id.x >= size.x || id.y >= size.y {
        return;
    }
    let n = equirect_to_dir(texel_uv(id.xy));
    let frame = tangent_frame(n);
    let count = u32(params.p.y);
    let lod = params.p.x;
    var sum = vec3f(0.0);
    for (var i = 0u; i < count; i++) {
        let xi = hammersley(i, count);
        let r = sqrt(xi.y);
        let phi = 2.0 * PI * xi.x;
        let l = frame * vec3f(r * cos(phi), r * sin(phi), sqrt(max(1.0 - xi.y, 0.0)));
        sum += textureSampleLevel(src, src_sampler, dir_to_equirect(l), lod).rgb;
    }
    textureStore(dst, id.xy, vec4f(sum / f32(count), 1.0));
}




// Split-sum DFG: x = N.V, y = perceptual roughness; r = scale A, g = bias B of F0;
// b = directional albedo of the Charlie sheen lobe at that sheen roughness (uniform
// hemisphere sampling: the lobe is too wide for importance sampling to pay).
@compute @workgroup_size(8, 8)
fn dfg(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(dst);
    if id.x >= size.x || id.y >= size.y {
        return;
    }
    let uv = texel_uv(id.xy);
    let n_dot_v = max(uv.x, 1e-4);
    let alpha = max(uv.y * uv.y, 1e-3);
    let v = vec3f(sqrt(1.0 - n_dot_v * n_dot_v), 0.0, n_dot_v);
    let count = u32(params.p.y);
    var a = 0.0;
    var b = 0.0;
    for (var i = 0u; i < count; i++) {
        let h = importance_sample_ggx(hammersley(i, count), alpha);
        let l = 2.0 * dot(v, h) * h - v;
        let n_dot_l = l.z;
        let n_dot_h = max(h.z, 0.0);
        let v_dot_h = max(dot(v, h), 0.0);
        if n_dot_l > 0.0 {
            // pdf = D N.H / (4 V.H); weight = F-free BRDF * N.L / pdf.
            let g = v_smith_ggx(n_dot_v, n_dot_l, alpha) * 4.0 * n_dot_l * v_dot_h / max(n_dot_h, 1e-6);
            let fc = pow(1.0 - v_dot_h, 5.0);
            a += (1.0 - fc) * g;
            b += fc * g;
        }
    }
    var sheen = 0.0;
    for (var i = 0u; i < count; i++) {
        let xi = hammersley(i, count);
        let cos_theta = xi.y;
        let sin_theta = sqrt(max(1.0 - cos_theta * cos_theta, 0.0));
        let phi = 2.0 * PI * xi.x;
        let l = vec3f(sin_theta * cos(phi), sin_theta * sin(phi), cos_theta);
        let h = normalize(v + l);
        sheen += d_charlie(uv.y, h.z) * v_neubelt(n_dot_v, l.z) * l.z * 2.0 * PI;
    }
    textureStore(dst, id.xy, vec4f(a / f32(count), b / f32(count), sheen / f32(count), 1.0));
}
