// Arbitrary output variables, appended to the material prelude: its vertex stage and
// Frame. Drawn by their own pass, only when some are asked for.

struct Aov {
    // World-space normal facing the camera; alpha 1 where a surface is hit.
    @location(0) normal: vec4f,
    // Distance from the camera along its view axis.
    @location(1) depth: f32,
}

@fragment
fn aov_fs(in: VertexOut, @builtin(front_facing) front: bool) -> Aov {
    var out: Aov;
    let n = normalize(in.normal);
    out.normal = vec4f(select(-n, n, front), 1.0);
    // The view axis: the ray through the centre of the frame.
    let far = frame.inv_view_proj * vec4f(0.0, 0.0, 1.0, 1.0);
    let forward = normalize(far.xyz / far.w - frame.camera_pos.xyz);
    out.depth = dot(in.world_pos - frame.camera_pos.xyz, forward);
    return out;
}
