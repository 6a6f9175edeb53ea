// The shadow pass: depth from one shadowed light (its layer's `ShadowView`), no colour.

@vertex
fn shadow_vs(v: VertexIn, o: ObjectIn) -> @builtin(position) vec4f {
    let model = mat4x4f(o.model_0, o.model_1, o.model_2, o.model_3);
    return caster.view_proj * model * vec4f(v.position, 1.0);
}
