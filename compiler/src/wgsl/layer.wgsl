// The lighting of one layer, instantiated once per layer with `_L` replaced by the
// layer's index and its `// #if` blocks kept for what that layer uses (see
// `features.rs`), as a GPU compiler inlines them anyway: each layer pays only for its
// own lobes.

// The roughness the layers below are seen through: the blur above plus this
// medium's scattering over its thickness (the talk's accumulated scattering).
fn layer_blur_L(l: LayerInputs, blur: f32) -> f32 {
    return blur + max(l.scattering, 0.0) * max(l.thickness, 0.0);
}

// Everything both passes need of a layer: GGX with multiple-scattering compensation
// (split-sum DFG, Fdez-Aguera 2019), Lambert diffuse of what the interface does not
// reflect, the talk's geometric opacity. `blur` widens the lobes of a layer seen
// through scattering media above it; `v` is the view direction as this layer sees it
// (refracted by the layers above, when they refract).
fn prepare_layer_L(l: LayerInputs, v: vec3f, blur: f32) -> LayerShading {
    var s: LayerShading;
    s.n = l.normal;
    s.n_dot_v = max(dot(s.n, v), MIN_COSINE);
    s.roughness = clamp(l.roughness + blur, MIN_ROUGHNESS, 1.0);
    s.alpha = s.roughness * s.roughness;
    s.f0 = mix(l.f0_dielectric, l.albedo, l.metalness);
// #if DIFFUSE
    s.diffuse_albedo = l.albedo * (1.0 - l.metalness) * (1.0 - l.transmittance);
// #endif
    let dfg = textureSampleLevel(dfg_lut, clamp_sampler, vec2f(s.n_dot_v, s.roughness), 0.0).xy;
    // The lobe is glTF's mix(dielectric_brdf, metal_brdf, metallic): each end has its
    // own multiple-scattering compensation, so the directional albedo is the mix of
    // theirs (one compensation of the mixed F0 is quadratic in metalness, darker).
    // What the dielectric does not reflect is what the diffuse and the layers below can
    // use (the metal share passes nothing), so no layer gains energy.
    s.f0_dielectric = l.f0_dielectric;
    let lobe = vec3f(dfg.x + dfg.y);
// #if MULTIPLE_SCATTERING
    let energy_dielectric = vec3f(1.0) + s.f0_dielectric * (1.0 / max(lobe, vec3f(1e-3)) - 1.0);
    let energy_metal = vec3f(1.0) + l.albedo * (1.0 / max(lobe, vec3f(1e-3)) - 1.0);
// #endif
// #if !MULTIPLE_SCATTERING
    let energy_dielectric = vec3f(1.0);
    let energy_metal = vec3f(1.0);
// #endif
    s.e_dielectric = min((s.f0_dielectric * dfg.x + vec3f(dfg.y)) * energy_dielectric, vec3f(1.0));
    let e_metal = min((l.albedo * dfg.x + vec3f(dfg.y)) * energy_metal, vec3f(1.0));
    s.e_spec = mix(s.e_dielectric, e_metal, l.metalness);
    // Single scattering of the mixed F0 is the mix of the ends' (linear in F0); the
    // rest of the albedo is the compensation, lit as a diffuse-shaped lobe (the
    // multiple-scattering lobe of Fdez-Aguera 2019 for IBL and Kulla and Conty 2017's
    // view-dependent half for lights): scaling the single lobe instead puts the
    // energy into the highlight (against the reference renderer, the grid's local
    // FLIP went from 0.155 to 0.133 with this).
    s.e_multiple = max(s.e_spec - (s.f0 * dfg.x + vec3f(dfg.y)), vec3f(0.0));
// #if THIN_FILM
    s.thin_film_intensity = clamp(l.thin_film_intensity, 0.0, 1.0);
    s.thin_film_thickness = max(l.thin_film_thickness, 0.0);
    // The lobe's albedo takes the film's offset at the view angle.
    s.e_spec = apply_thin_film(s.e_spec, s.n_dot_v, s.thin_film_thickness, s.thin_film_intensity, s.f0);
    s.e_multiple = min(s.e_multiple, s.e_spec);
    s.e_dielectric = apply_thin_film(s.e_dielectric, s.n_dot_v, s.thin_film_thickness, s.thin_film_intensity, s.f0_dielectric);
// #endif
// #if COVERAGE
    s.opacity = geometric_opacity(s.n_dot_v, l.density, l.thickness);
// #endif
// #if !COVERAGE
    s.opacity = 1.0;
// #endif
// #if TRANSMISSION
    s.passed = s.opacity * transmission_of(vec3f(1.0) - s.e_dielectric) * (l.transmittance * (1.0 - l.metalness));
// #endif
// #if TRANSMISSION && ABSORPTION
    s.thickness = max(l.thickness, 0.0);
    s.absorption = transmission_of(l.absorption);
// #endif
// #if SHEEN
    // The sheen lobe sits on top of the layer's other lobes and takes its directional
    // albedo (DFG LUT channel b) from them, as KHR_materials_sheen's albedo scaling.
    s.sheen_color = l.sheen_color;
    s.sheen_roughness = clamp(l.sheen_roughness, MIN_ROUGHNESS, 1.0);
    s.e_sheen = textureSampleLevel(dfg_lut, clamp_sampler, vec2f(s.n_dot_v, s.sheen_roughness), 0.0).z;
    s.sheen_scale = 1.0 - max(l.sheen_color.r, max(l.sheen_color.g, l.sheen_color.b)) * s.e_sheen;
// #if TRANSMISSION
    s.passed *= s.sheen_scale;
// #endif
// #endif
// #if DIFFUSE_TRANSMISSION
    s.diffuse_transmission = clamp(l.diffuse_transmission, 0.0, 1.0);
    // KHR_materials_diffuse_transmission's BTDF is the transmission colour's, not the
    // base colour's; the metal and transmission shares pass it no more than the diffuse.
    s.diffuse_transmission_color = clamp(l.diffuse_transmission_color, vec3f(0.0), vec3f(1.0))
        * ((1.0 - l.metalness) * (1.0 - l.transmittance));
// #endif
// #if ANISOTROPY
    // KHR_materials_anisotropy: the lobe stretches along the direction to
    // mix(alpha, 1, strength^2) and keeps alpha across it.
    s.anisotropy = clamp(l.anisotropy_strength, 0.0, 1.0);
    s.at = mix(s.alpha, 1.0, s.anisotropy * s.anisotropy);
    s.ab = s.alpha;
    s.aniso_t = l.anisotropy_direction;
    s.aniso_b = normalize(cross(s.n, s.aniso_t));
// #endif
    return s;
}

// The image-based pass of one layer: pre-filtered radiance at the lobe's roughness
// and diffuse irradiance. Light reaching the layers below crosses the medium twice;
// the way in re-uses the view path's absorption (the talk's optimisation). `v` is the
// outside view: the reflection leaves through the same interfaces it came in by.
fn ibl_layer_L(s: LayerShading, v: vec3f, occlusion: f32) -> Contribution {
    var r = reflect(-v, s.n);
// #if ANISOTROPY
    // The bent normal of the glTF sample renderer: the reflection leans along the
    // stretched lobe, more the smoother and the more anisotropic the surface.
    let aniso_tangent = cross(s.aniso_b, v);
    let aniso_normal = cross(aniso_tangent, s.aniso_b);
    let bend = 1.0 - s.anisotropy * (1.0 - s.roughness);
    let bend2 = bend * bend;
    let bent = mix(aniso_normal, s.n, bend2 * bend2);
    if dot(bent, bent) > 1e-12 {
        r = reflect(-v, normalize(bent));
    }
// #endif
    // A rough lobe's energy leans from the mirror direction towards the normal (the
    // dominant direction of Lagarde and de Rousiers, Moving Frostbite to PBR, 2014).
    let lobe_alpha = s.roughness * s.roughness;
    let towards_mirror = (1.0 - lobe_alpha) * (sqrt(1.0 - lobe_alpha) + lobe_alpha);
    r = normalize(mix(s.n, r, towards_mirror));
    let mip = s.roughness * (frame.env.x - 1.0);
// #if DIFFUSE || SHEEN || MULTIPLE_SCATTERING
    let irradiance = textureSampleLevel(env_irradiance, env_sampler, dir_to_equirect(s.n), 0.0).rgb;
// #endif
    var radiance = textureSampleLevel(env_specular, env_sampler, dir_to_equirect(r), mip).rgb * (s.e_spec - s.e_multiple);
// #if MULTIPLE_SCATTERING
    radiance += irradiance * s.e_multiple;
// #endif
// #if DIFFUSE
    var diffuse = s.diffuse_albedo * irradiance;
// #if DIFFUSE_TRANSMISSION
    let behind = textureSampleLevel(env_irradiance, env_sampler, dir_to_equirect(-s.n), 0.0).rgb;
    diffuse = mix(diffuse, behind * s.diffuse_transmission_color, s.diffuse_transmission);
// #endif
    radiance += (vec3f(1.0) - s.e_dielectric) * diffuse;
// #endif
// #if SHEEN
    radiance = radiance * s.sheen_scale + s.sheen_color * s.e_sheen * irradiance;
// #endif
    var out: Contribution;
    // What the layer does not cover passes by; what crosses its medium is absorbed.
// #if COVERAGE
    out.radiance = radiance * (frame.env.y * occlusion * s.opacity);
    out.transmission = Transmission(1.0 - s.opacity);
// #endif
// #if !COVERAGE
    out.radiance = radiance * (frame.env.y * occlusion);
    out.transmission = Transmission(0.0);
// #endif
// #if TRANSMISSION && ABSORPTION
    out.transmission += s.passed * direct_absorption(s.n_dot_v, s.n_dot_v, s.absorption, s.thickness);
// #endif
// #if TRANSMISSION && !ABSORPTION
    out.transmission += s.passed;
// #endif
    return out;
}

// #if LIGHTS
// The direct pass of one layer for one light; light to and from the layers below is
// absorbed along both paths (the talk's DirectAbsorption). `v` and `light` are as this
// layer sees them (refracted by the layers above, when they refract).
fn direct_layer_L(s: LayerShading, v: vec3f, light: LightSample) -> Contribution {
    let n_dot_l = dot(s.n, light.l);
    var radiance = vec3f(0.0);
    if n_dot_l > 0.0 {
        let h = normalize(v + light.l);
        let n_dot_h = max(dot(s.n, h), 0.0);
// #if SPECULAR
        var f = fresnel_schlick(s.f0, max(dot(v, h), 0.0));
// #if THIN_FILM
        f = apply_thin_film(f, max(dot(v, h), 0.0), s.thin_film_thickness, s.thin_film_intensity, s.f0);
// #endif
        var dv = d_ggx(n_dot_h, s.alpha) * v_smith_ggx(s.n_dot_v, n_dot_l, s.alpha);
// #if ANISOTROPY
        dv = d_ggx_anisotropic(n_dot_h, dot(s.aniso_t, h), dot(s.aniso_b, h), s.at, s.ab)
            * v_smith_ggx_anisotropic(s, dot(s.aniso_t, v), dot(s.aniso_b, v), dot(s.aniso_t, light.l), dot(s.aniso_b, light.l), n_dot_l);
// #endif
        radiance = f * dv + s.e_multiple / PI;
// #endif
// #if !SPECULAR
        // GGX at alpha = 1 in closed form: D = 1 / pi, V = 1 / (2 (N.L + N.V))
        // (passes::ROUGH_SPECULAR).
        let f = fresnel_schlick(s.f0, max(dot(v, h), 0.0));
        radiance = f * (0.5 / (PI * (n_dot_l + s.n_dot_v))) + s.e_multiple / PI;
// #endif
// #if DIFFUSE
        var f_dielectric = fresnel_schlick(s.f0_dielectric, max(dot(v, h), 0.0));
// #if THIN_FILM
        f_dielectric = apply_thin_film(f_dielectric, max(dot(v, h), 0.0), s.thin_film_thickness, s.thin_film_intensity, s.f0_dielectric);
// #endif
        var diff = s.diffuse_albedo * (vec3f(1.0) - f_dielectric) / PI;
// #if DIFFUSE_TRANSMISSION
        // The transmitted share of the diffuse lobe is lit from behind (below).
        diff *= 1.0 - s.diffuse_transmission;
// #endif
        radiance += diff;
// #endif
// #if SHEEN
        let sheen = s.sheen_color * (d_charlie(s.sheen_roughness, n_dot_h) * v_neubelt(s.n_dot_v, n_dot_l));
        radiance = radiance * s.sheen_scale + sheen;
// #endif
        radiance *= light.radiance * n_dot_l;
    }
// #if DIFFUSE && DIFFUSE_TRANSMISSION
    if n_dot_l < 0.0 {
        // Light from behind passes the surface diffusely (thin-walled, Lambertian) and
        // leaves through the interface towards the viewer, as in the image-based pass.
        let btdf = (vec3f(1.0) - s.e_dielectric) * s.diffuse_transmission * s.diffuse_transmission_color / PI;
        radiance -= btdf * light.radiance * n_dot_l;
    }
// #endif
    var out: Contribution;
// #if COVERAGE
    out.radiance = radiance * s.opacity;
    out.transmission = Transmission(1.0 - s.opacity);
// #endif
// #if !COVERAGE
    out.radiance = radiance;
    out.transmission = Transmission(0.0);
// #endif
// #if TRANSMISSION && ABSORPTION
    out.transmission += s.passed * direct_absorption(s.n_dot_v, max(n_dot_l, MIN_COSINE), s.absorption, s.thickness);
// #endif
// #if TRANSMISSION && !ABSORPTION
    out.transmission += s.passed;
// #endif
    return out;
}
// #endif
