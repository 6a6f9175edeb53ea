//! Buffers, primitives (validated, then read with the gltf crate's reader), normals,
//! MikkTSpace tangents, the node hierarchy, cameras and lights.

use glam::{Mat4, Vec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;
use gltf::Document;
use lacquer_schema::{Camera, Instance, Light, LightKind, Material, Mesh, Scene, Severity};

use crate::{Ctx, ImportError};

/// Every buffer of the document, resolved and checked against its declared byteLength.
pub(crate) fn load_buffers(ctx: &Ctx, doc: &Document, bin: Option<&[u8]>) -> Result<Vec<Vec<u8>>, ImportError> {
    let mut out = Vec::new();
    for buffer in doc.buffers() {
        let i = buffer.index();
        let meshopt_fallback = ["EXT_meshopt_compression", "KHR_meshopt_compression"]
            .iter()
            .find(|e| buffer.extension_value(e).and_then(|v| v.get("fallback")).and_then(|f| f.as_bool()) == Some(true));
        if let (Some(ext), gltf::buffer::Source::Bin) = (meshopt_fallback, buffer.source()) {
            return Err(ctx.invalid(format!(
                "buffer {i} is {ext}'s fallback and holds no data: its views are meshoptimizer-compressed, which Lacquer cannot decode"
            )));
        }
        let (mut data, from) = match buffer.source() {
            gltf::buffer::Source::Bin => match bin {
                Some(b) => (b.to_vec(), "the GLB BIN chunk".to_string()),
                None => {
                    return Err(ctx.invalid(format!("buffer {i} has no uri, so it is the GLB BIN chunk, but there is none")))
                }
            },
            gltf::buffer::Source::Uri(uri) => {
                // Refused before reading when it declares more than the limit.
                let max = ctx.opts.limits.max_buffer_bytes;
                if buffer.length() as u64 > max {
                    return Err(ctx.data_err(format!(
                        "buffer {i} declares {} bytes, over the limit of {max} ({} raises it)",
                        buffer.length(),
                        lacquer_schema::limits::MAX_BUFFER_BYTES_FLAG
                    )));
                }
                (ctx.read_uri(uri, &format!("buffer {i}"))?, format!("\"{}\"", crate::shorten(uri)))
            }
        };
        if data.len() < buffer.length() {
            return Err(ctx.data_err(format!(
                "buffer {i} declares {} bytes but {from} holds {}",
                buffer.length(),
                data.len()
            )));
        }
        data.truncate(buffer.length());
        out.push(data);
    }
    Ok(out)
}

fn check_view(ctx: &Ctx, view: &gltf::buffer::View, buffers: &[Vec<u8>]) -> Result<(), ImportError> {
    let b = view.buffer().index();
    let held = buffers.get(b).map_or(0, |d| d.len());
    match view.offset().checked_add(view.length()) {
        Some(end) if end <= held => Ok(()),
        end => Err(ctx.data_err(format!(
            "buffer view {} covers bytes {}..{} but buffer {b} holds {held}",
            view.index(),
            view.offset(),
            end.map_or("overflow".into(), |e| e.to_string())
        ))),
    }
}

/// Checks the view `range` (offset, element size, stride, count) lies inside `view`.
pub(crate) fn check_range(
    ctx: &Ctx,
    what: &str,
    view: &gltf::buffer::View,
    offset: usize,
    elem: usize,
    count: usize,
    buffers: &[Vec<u8>],
) -> Result<(), ImportError> {
    check_view(ctx, view, buffers)?;
    let stride = view.stride().unwrap_or(elem);
    if stride < elem {
        return Err(ctx.data_err(format!(
            "{what}: buffer view {} has byteStride {stride}, smaller than the {elem}-byte element",
            view.index()
        )));
    }
    let end = count
        .checked_sub(1)
        .and_then(|n| n.checked_mul(stride))
        .and_then(|x| x.checked_add(elem))
        .and_then(|x| x.checked_add(offset));
    match end {
        Some(end) if end <= view.length() => Ok(()),
        end => Err(ctx.data_err(format!(
            "{what} reads bytes {offset}..{} but buffer view {} holds {}",
            end.map_or("overflow".into(), |e| e.to_string()),
            view.index(),
            view.length()
        ))),
    }
}

fn type_name(d: Dimensions, t: DataType) -> String {
    let d = match d {
        Dimensions::Scalar => "SCALAR",
        Dimensions::Vec2 => "VEC2",
        Dimensions::Vec3 => "VEC3",
        Dimensions::Vec4 => "VEC4",
        Dimensions::Mat2 => "MAT2",
        Dimensions::Mat3 => "MAT3",
        Dimensions::Mat4 => "MAT4",
    };
    let t = match t {
        DataType::I8 => "BYTE",
        DataType::U8 => "UNSIGNED_BYTE",
        DataType::I16 => "SHORT",
        DataType::U16 => "UNSIGNED_SHORT",
        DataType::U32 => "UNSIGNED_INT",
        DataType::F32 => "FLOAT",
    };
    format!("{d} {t}")
}

/// Validates an accessor before the gltf reader sees it: its type, count, and every byte
/// range (base view and sparse indices and values) inside its buffers.
fn check_accessor(
    ctx: &Ctx,
    acc: &gltf::Accessor,
    what: &str,
    dims: Dimensions,
    types: &[DataType],
    buffers: &[Vec<u8>],
) -> Result<(), ImportError> {
    let i = acc.index();
    let label = format!("accessor {i} ({what})");
    if acc.dimensions() != dims || !types.contains(&acc.data_type()) {
        let expected: Vec<String> = types.iter().map(|t| type_name(dims, *t)).collect();
        return Err(ctx.data_err(format!(
            "{label} is {}, expected {}",
            type_name(acc.dimensions(), acc.data_type()),
            expected.join(" or ")
        )));
    }
    let count = acc.count();
    if count == 0 {
        return Err(ctx.data_err(format!("{label} has count 0")));
    }
    // Before anything is allocated for it (one without a view is zeros we allocate).
    let max = ctx.opts.limits.max_accessor_elements;
    if count as u64 > max {
        return Err(ctx.data_err(format!(
            "{label} has {count} elements, over the limit of {max} ({} raises it)",
            lacquer_schema::limits::MAX_ACCESSOR_ELEMENTS_FLAG
        )));
    }
    let elem = acc.size();
    if let Some(view) = acc.view() {
        check_range(ctx, &format!("accessor {i}"), &view, acc.offset(), elem, count, buffers)?;
    }
    if let Some(sparse) = acc.sparse() {
        let n = sparse.count();
        if n == 0 || n > count {
            return Err(ctx.data_err(format!("{label} has sparse count {n}, expected 1..={count}")));
        }
        let idx = sparse.indices();
        check_range(
            ctx,
            &format!("accessor {i} sparse indices"),
            &idx.view(),
            idx.offset(),
            idx.index_type().size(),
            n,
            buffers,
        )?;
        let vals = sparse.values();
        check_range(ctx, &format!("accessor {i} sparse values"), &vals.view(), vals.offset(), elem, n, buffers)?;
    }
    Ok(())
}

/// Collects a reader's items, or zeros (an accessor with neither view nor sparse data).
fn collect_or_zeros<T: Clone>(iter: Option<impl Iterator<Item = T>>, count: usize, zero: T) -> Vec<T> {
    match iter {
        Some(it) => it.collect(),
        None => vec![zero; count],
    }
}

/// The (component type, normalized) pairs a vertex attribute may have: the core
/// specification's, plus KHR_mesh_quantization's when the file uses it.
fn attribute_types(semantic: &str, quantized: bool) -> &'static [(DataType, bool)] {
    use DataType::*;
    const FLOAT: &[(DataType, bool)] = &[(F32, false)];
    const POSITION_Q: &[(DataType, bool)] = &[
        (F32, false),
        (I8, false),
        (I8, true),
        (U8, false),
        (U8, true),
        (I16, false),
        (I16, true),
        (U16, false),
        (U16, true),
    ];
    const DIRECTION_Q: &[(DataType, bool)] = &[(F32, false), (I8, true), (I16, true)];
    const TEXCOORD: &[(DataType, bool)] = &[(F32, false), (U8, true), (U16, true)];
    const TEXCOORD_Q: &[(DataType, bool)] = POSITION_Q;
    match (semantic, quantized) {
        ("POSITION", true) => POSITION_Q,
        ("NORMAL" | "TANGENT", true) => DIRECTION_Q,
        ("COLOR_0", _) => TEXCOORD,
        (s, q) if s.starts_with("TEXCOORD") => {
            if q {
                TEXCOORD_Q
            } else {
                TEXCOORD
            }
        }
        _ => FLOAT,
    }
}

/// Checks a vertex attribute's accessor (`check_accessor`) and its normalized flag against
/// `attribute_types`, naming what the attribute may be.
#[allow(clippy::too_many_arguments)]
fn check_attribute(
    ctx: &Ctx,
    acc: &gltf::Accessor,
    semantic: &str,
    what: &str,
    dims: Dimensions,
    quantized: bool,
    buffers: &[Vec<u8>],
) -> Result<(), ImportError> {
    let allowed = attribute_types(semantic, quantized);
    let mut types: Vec<DataType> = allowed.iter().map(|(t, _)| *t).collect();
    types.dedup();
    let here = (acc.data_type(), acc.normalized());
    if acc.dimensions() == dims && !allowed.contains(&here) {
        let name = |(t, n): (DataType, bool)| format!("{}{}", type_name(dims, t), if n { " normalized" } else { "" });
        let expected: Vec<String> = allowed.iter().map(|&a| name(a)).collect();
        let hint = if quantized { "" } else { " (integer types need KHR_mesh_quantization)" };
        return Err(ctx.data_err(format!(
            "accessor {} ({what}) is {}, expected {}{hint}",
            acc.index(),
            name(here),
            expected.join(" or ")
        )));
    }
    check_accessor(ctx, acc, what, dims, &types, buffers)
}

/// One component as a float: normalized integers as the specification maps them
/// (signed: max(c / max, -1); unsigned: c / max), other integers as their value.
fn component(bytes: &[u8], t: DataType, normalized: bool) -> f32 {
    let b = |k: usize| bytes.get(k).copied().unwrap_or(0);
    match t {
        DataType::F32 => f32::from_le_bytes([b(0), b(1), b(2), b(3)]),
        DataType::I8 => {
            let v = f32::from(b(0) as i8);
            if normalized {
                (v / 127.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U8 => f32::from(b(0)) / if normalized { 255.0 } else { 1.0 },
        DataType::I16 => {
            let v = f32::from(i16::from_le_bytes([b(0), b(1)]));
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U16 => f32::from(u16::from_le_bytes([b(0), b(1)])) / if normalized { 65535.0 } else { 1.0 },
        DataType::U32 => u32::from_le_bytes([b(0), b(1), b(2), b(3)]) as f32,
    }
}

/// A checked accessor's elements as `K` floats each (`component`), sparse substitutions
/// applied; zeros without a view, components past the accessor's (COLOR_0 VEC3's alpha)
/// `fill`.
fn read_floats<const K: usize>(acc: &gltf::Accessor, buffers: &[Vec<u8>], fill: f32) -> Vec<[f32; K]> {
    let (t, normalized, n) = (acc.data_type(), acc.normalized(), acc.count());
    let (size, dims) = (t.size(), acc.dimensions().multiplicity());
    let element = |data: &[u8], at: usize| {
        let mut v = [fill; K];
        for (k, c) in v.iter_mut().enumerate().take(dims) {
            *c = component(data.get(at + k * size..).unwrap_or(&[]), t, normalized);
        }
        v
    };
    let bytes = |view: &gltf::buffer::View| {
        let data = buffers.get(view.buffer().index()).map_or(&[][..], |d| d.as_slice());
        data.get(view.offset()..view.offset() + view.length()).unwrap_or(&[])
    };
    let mut out = vec![[0.0; K]; n];
    if let Some(view) = acc.view() {
        let data = bytes(&view);
        let stride = view.stride().unwrap_or(acc.size());
        for (i, v) in out.iter_mut().enumerate() {
            *v = element(data, acc.offset() + i * stride);
        }
    }
    if let Some(sparse) = acc.sparse() {
        let (idx, vals) = (sparse.indices(), sparse.values());
        let (idata, vdata) = (bytes(&idx.view()), bytes(&vals.view()));
        let isize = idx.index_type().size();
        let itype = match idx.index_type() {
            gltf::accessor::sparse::IndexType::U8 => DataType::U8,
            gltf::accessor::sparse::IndexType::U16 => DataType::U16,
            gltf::accessor::sparse::IndexType::U32 => DataType::U32,
        };
        for j in 0..sparse.count() {
            let at = idx.offset() + j * isize;
            let i = component(idata.get(at..).unwrap_or(&[]), itype, false) as usize;
            if let Some(v) = out.get_mut(i) {
                *v = element(vdata, vals.offset() + j * acc.size());
            }
        }
    }
    out
}

fn primitive_label(mesh: &gltf::Mesh, p: usize) -> String {
    match mesh.name() {
        Some(n) => format!("mesh {} (\"{n}\") primitive {p}", mesh.index()),
        None => format!("mesh {} primitive {p}", mesh.index()),
    }
}

/// The document's KHR_materials_variants names (into `scene`), and the index of the one
/// `--variant` selects; a name the document lacks is an error listing those it has.
pub(crate) fn material_variants(ctx: &Ctx, doc: &Document, scene: &mut Scene) -> Result<Option<usize>, ImportError> {
    let pointer = "/extensions/KHR_materials_variants/variants";
    if let Some(list) = doc.extension_value("KHR_materials_variants").and_then(|v| v.get("variants")) {
        let Some(list) = list.as_array() else {
            return Err(ctx.invalid(format!("{pointer} is not an array")));
        };
        for (i, v) in list.iter().enumerate() {
            match v.get("name").and_then(|n| n.as_str()) {
                Some(name) => scene.material_variants.push(name.to_string()),
                None => return Err(ctx.invalid(format!("{pointer}/{i}/name is missing or not a string"))),
            }
        }
    }
    let Some(name) = &ctx.opts.material_variant else { return Ok(None) };
    match scene.material_variants.iter().position(|v| v == name) {
        Some(i) => Ok(Some(i)),
        None => Err(ImportError::UnknownVariant {
            file: ctx.file.clone(),
            name: name.clone(),
            available: if scene.material_variants.is_empty() {
                "none".to_string()
            } else {
                scene.material_variants.iter().map(|v| format!("\"{v}\"")).collect::<Vec<_>>().join(", ")
            },
        }),
    }
}

/// The material a primitive takes in `variant` (KHR_materials_variants' mappings), or
/// its own; indices out of range are errors naming the mapping.
fn variant_material(
    ctx: &Ctx,
    primitive: &gltf::Primitive,
    pointer: &str,
    variant: Option<usize>,
    variants: usize,
    materials: usize,
) -> Result<Option<usize>, ImportError> {
    let own = primitive.material().index();
    let Some(ext) = primitive.extension_value("KHR_materials_variants") else { return Ok(own) };
    let pointer = format!("{pointer}/extensions/KHR_materials_variants/mappings");
    let Some(mappings) = ext.get("mappings").and_then(|m| m.as_array()) else {
        return Err(ctx.invalid(format!("{pointer} is missing or not an array")));
    };
    let mut chosen = own;
    for (k, mapping) in mappings.iter().enumerate() {
        let index = |v: Option<&serde_json::Value>| v.and_then(|v| v.as_u64()).map(|v| v as usize);
        let material = index(mapping.get("material"))
            .filter(|&m| m < materials)
            .ok_or_else(|| ctx.invalid(format!("{pointer}/{k}/material is not one of the file's {materials} materials")))?;
        let Some(list) = mapping.get("variants").and_then(|v| v.as_array()) else {
            return Err(ctx.invalid(format!("{pointer}/{k}/variants is missing or not an array")));
        };
        for (j, v) in list.iter().enumerate() {
            let v = index(Some(v)).filter(|&v| v < variants).ok_or_else(|| {
                ctx.invalid(format!("{pointer}/{k}/variants/{j} is not one of the file's {variants} variants"))
            })?;
            if Some(v) == variant {
                chosen = Some(material);
            }
        }
    }
    Ok(chosen)
}

/// One glTF primitive as a triangle-list `Mesh`; None (with a warning) when it cannot be
/// drawn. `variants`: the selected KHR_materials_variants variant, and how many there are.
pub(crate) fn read_primitive(
    ctx: &mut Ctx,
    mesh: &gltf::Mesh,
    primitive: &gltf::Primitive,
    buffers: &[Vec<u8>],
    materials: &[Material],
    variants: (Option<usize>, usize),
) -> Result<Option<Mesh>, ImportError> {
    let p = primitive.index();
    let label = primitive_label(mesh, p);
    let pointer = format!("/meshes/{}/primitives/{p}", mesh.index());
    let mode = primitive.mode();
    if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
        ctx.warn(
            "primitive-mode-unsupported",
            format!("{pointer}/mode"),
            format!("{label} has mode {mode:?}; only triangles are drawn, so it is skipped"),
        );
        return Ok(None);
    }
    let Some(pos_acc) = primitive.get(&gltf::Semantic::Positions) else {
        ctx.warn(
            "primitive-no-positions",
            format!("{pointer}/attributes"),
            format!("{label} has no POSITION attribute and is skipped"),
        );
        return Ok(None);
    };
    if primitive.extension_value("KHR_draco_mesh_compression").is_some() {
        if let Some((semantic, _)) = primitive.attributes().find(|(_, a)| a.view().is_none() && a.sparse().is_none()) {
            return Err(ctx.invalid(format!(
                "{pointer}: {label} is KHR_draco_mesh_compression-compressed, which Lacquer cannot decode, and its {semantic:?} accessor has no uncompressed fallback data"
            )));
        }
    }
    let what = |s: &str| format!("{s} of {label}");
    let quantized = ctx.mesh_quantization;
    check_attribute(ctx, &pos_acc, "POSITION", &what("POSITION"), Dimensions::Vec3, quantized, buffers)?;
    let n = pos_acc.count();
    let normal_acc = primitive.get(&gltf::Semantic::Normals);
    let tangent_acc = primitive.get(&gltf::Semantic::Tangents);
    let uv0_acc = primitive.get(&gltf::Semantic::TexCoords(0));
    let uv1_acc = primitive.get(&gltf::Semantic::TexCoords(1));
    let checks: [(Option<&gltf::Accessor>, &str, Dimensions); 4] = [
        (normal_acc.as_ref(), "NORMAL", Dimensions::Vec3),
        (tangent_acc.as_ref(), "TANGENT", Dimensions::Vec4),
        (uv0_acc.as_ref(), "TEXCOORD_0", Dimensions::Vec2),
        (uv1_acc.as_ref(), "TEXCOORD_1", Dimensions::Vec2),
    ];
    // TEXCOORD_2 and up (the vertex has `UV_SETS`), and COLOR_0 (VEC3 or VEC4).
    let mut extra_uv_accs = Vec::new();
    for set in 2.. {
        let Some(acc) = primitive.get(&gltf::Semantic::TexCoords(set)) else { break };
        if set < lacquer_schema::UV_SETS {
            extra_uv_accs.push(acc);
        } else {
            ctx.warn(
                "texcoord-set-unsupported",
                format!("{pointer}/attributes/TEXCOORD_{set}"),
                format!(
                    "{label} has TEXCOORD_{set}; the renderer carries TEXCOORD_0..{}, so it is not read",
                    lacquer_schema::UV_SETS - 1
                ),
            );
        }
    }
    let color_acc = primitive.get(&gltf::Semantic::Colors(0));
    let color_dims = match color_acc.as_ref().map(|a| a.dimensions()) {
        Some(Dimensions::Vec3) => Dimensions::Vec3,
        _ => Dimensions::Vec4,
    };
    let extra_names: Vec<String> = (2..2 + extra_uv_accs.len()).map(|k| format!("TEXCOORD_{k}")).collect();
    let extra_checks = extra_uv_accs.iter().zip(&extra_names).map(|(a, name)| (Some(a), name.as_str(), Dimensions::Vec2));
    let color_check = (color_acc.as_ref(), "COLOR_0", color_dims);
    for (acc, name, dims) in checks.into_iter().chain(extra_checks).chain([color_check]) {
        if let Some(acc) = acc {
            check_attribute(ctx, acc, name, &what(name), dims, quantized, buffers)?;
            if acc.count() != n {
                return Err(ctx.data_err(format!(
                    "accessor {} ({}) has {} elements but POSITION has {n}",
                    acc.index(),
                    what(name),
                    acc.count()
                )));
            }
        }
    }
    if let Some(acc) = primitive.indices() {
        check_accessor(
            ctx,
            &acc,
            &what("indices"),
            Dimensions::Scalar,
            &[DataType::U8, DataType::U16, DataType::U32],
            buffers,
        )?;
    }

    let reader = primitive.reader(|b| buffers.get(b.index()).map(|d| d.as_slice()));
    // Every attribute through one reader: float, normalized and (KHR_mesh_quantization)
    // integer components alike.
    let positions: Vec<[f32; 3]> = read_floats(&pos_acc, buffers, 0.0);
    let mut normals: Option<Vec<[f32; 3]>> = normal_acc.as_ref().map(|a| read_floats(a, buffers, 0.0));
    // Quantized normals are unit length only to their precision.
    if normal_acc.as_ref().is_some_and(|a| a.data_type() != DataType::F32) {
        for n in normals.iter_mut().flatten() {
            *n = Vec3::from(*n).try_normalize().unwrap_or(Vec3::Z).to_array();
        }
    }
    let file_tangents: Option<Vec<[f32; 4]>> = tangent_acc.as_ref().map(|a| read_floats(a, buffers, 0.0));
    let uv0: Vec<[f32; 2]> = match &uv0_acc {
        Some(a) => read_floats(a, buffers, 0.0),
        None => vec![[0.0; 2]; n],
    };
    let uv1: Option<Vec<[f32; 2]>> = uv1_acc.as_ref().map(|a| read_floats(a, buffers, 0.0));
    let extra_uvs: Vec<Vec<[f32; 2]>> = extra_uv_accs.iter().map(|a| read_floats(a, buffers, 0.0)).collect();
    let colors: Option<Vec<[f32; 4]>> = color_acc.as_ref().map(|a| read_floats(a, buffers, 1.0));
    let raw_indices: Vec<u32> = match primitive.indices() {
        Some(acc) => collect_or_zeros(reader.read_indices().map(|i| i.into_u32()), acc.count(), 0u32),
        None => (0..n as u32).collect(),
    };

    for (name, len) in [("POSITION", positions.len()), ("indices", raw_indices.len())] {
        let expected = if name == "indices" { primitive.indices().map_or(n, |a| a.count()) } else { n };
        if len != expected {
            return Err(ctx.data_err(format!("{label}: {name} yielded {len} elements, expected {expected}")));
        }
    }
    fn first_non_finite<const K: usize>(v: &[[f32; K]]) -> Option<(usize, [f32; K])> {
        v.iter().enumerate().find(|(_, x)| x.iter().any(|c| !c.is_finite())).map(|(i, x)| (i, *x))
    }
    if let Some((i, v)) = first_non_finite(&positions) {
        return Err(ctx.data_err(format!("{label}: POSITION {i} is not finite ({v:?})")));
    }
    if let Some((i, v)) = normals.as_deref().and_then(first_non_finite) {
        return Err(ctx.data_err(format!("{label}: NORMAL {i} is not finite ({v:?})")));
    }
    if let Some((i, v)) = file_tangents.as_deref().and_then(first_non_finite) {
        return Err(ctx.data_err(format!("{label}: TANGENT {i} is not finite ({v:?})")));
    }
    if let Some((i, v)) = first_non_finite(&uv0) {
        return Err(ctx.data_err(format!("{label}: TEXCOORD_0 {i} is not finite ({v:?})")));
    }
    if let Some((i, v)) = uv1.as_deref().and_then(first_non_finite) {
        return Err(ctx.data_err(format!("{label}: TEXCOORD_1 {i} is not finite ({v:?})")));
    }
    for (k, uv) in extra_uvs.iter().enumerate() {
        if let Some((i, v)) = first_non_finite(uv) {
            return Err(ctx.data_err(format!("{label}: TEXCOORD_{} {i} is not finite ({v:?})", k + 2)));
        }
    }
    if let Some((i, v)) = colors.as_deref().and_then(first_non_finite) {
        return Err(ctx.data_err(format!("{label}: COLOR_0 {i} is not finite ({v:?})")));
    }
    if let Some((i, &ix)) = raw_indices.iter().enumerate().find(|(_, &ix)| ix as usize >= n) {
        return Err(ctx.data_err(format!("{label}: index {i} is {ix} but there are only {n} vertices")));
    }

    // Strips and fans become lists.
    let mut indices = match mode {
        Mode::TriangleStrip => {
            let mut out = Vec::with_capacity(raw_indices.len().saturating_sub(2) * 3);
            for k in 0..raw_indices.len().saturating_sub(2) {
                let (a, b, c) = (raw_indices[k], raw_indices[k + 1], raw_indices[k + 2]);
                if k % 2 == 0 {
                    out.extend([a, b, c]);
                } else {
                    out.extend([b, a, c]);
                }
            }
            out
        }
        Mode::TriangleFan => {
            let mut out = Vec::with_capacity(raw_indices.len().saturating_sub(2) * 3);
            for k in 1..raw_indices.len().saturating_sub(1) {
                out.extend([raw_indices[0], raw_indices[k], raw_indices[k + 1]]);
            }
            out
        }
        _ => raw_indices,
    };
    if indices.len() % 3 != 0 {
        ctx.warn(
            "primitive-partial-triangle",
            pointer.clone(),
            format!("{label} has {} indices, not a multiple of 3; the last partial triangle is dropped", indices.len()),
        );
        indices.truncate(indices.len() / 3 * 3);
    }

    // The spec: without NORMAL, flat normals MUST be computed and TANGENT MUST be ignored.
    let (positions, uv0, uv1, extra_uvs, colors, indices, normals, file_tangents) = match normals.take() {
        Some(n) => (positions, uv0, uv1, extra_uvs, colors, indices, n, file_tangents),
        None => {
            if file_tangents.is_some() {
                ctx.warn(
                    "tangents-ignored",
                    format!("{pointer}/attributes/TANGENT"),
                    format!(
                        "{label} has TANGENT but no NORMAL; the spec says the tangents are then ignored (normals are flat)"
                    ),
                );
            }
            let flat = FlatShaded::new(&positions, &indices);
            (
                flat.split(&positions),
                flat.split(&uv0),
                uv1.map(|u| flat.split(&u)),
                extra_uvs.iter().map(|u| flat.split(u)).collect(),
                colors.map(|c| flat.split(&c)),
                flat.indices,
                flat.normals,
                None,
            )
        }
    };

    let material = variant_material(ctx, primitive, &pointer, variants.0, variants.1, materials.len())?;
    let tangent_frame = material.and_then(|m| materials.get(m)).filter(|m| m.needs_tangents()).map(|m| m.tangent_uv_set());
    let mut mesh_out = Mesh {
        name: if mesh.primitives().len() > 1 {
            format!("{}#{p}", mesh.name().map_or_else(|| format!("mesh{}", mesh.index()), str::to_string))
        } else {
            mesh.name().map_or_else(|| format!("mesh{}", mesh.index()), str::to_string)
        },
        positions,
        normals,
        uv0,
        uv1,
        extra_uvs,
        colors,
        tangents: None,
        indices,
        material,
    };
    if let Some(uv_set) = tangent_frame {
        match file_tangents {
            Some(t) => mesh_out.tangents = Some(t),
            None => {
                if !mikktspace_tangents(&mut mesh_out, uv_set) {
                    ctx.diag(
                        Severity::Warning,
                        "tangents-failed",
                        pointer,
                        format!("{label}: MikkTSpace could not generate tangents; an arbitrary frame is used"),
                    );
                }
            }
        }
    }
    Ok(Some(mesh_out))
}

/// A triangle list with every corner its own vertex, each carrying its face's normal
/// (degenerate faces get +Z).
struct FlatShaded {
    /// The original vertex of each new vertex (one per corner).
    corners: Vec<u32>,
    indices: Vec<u32>,
    normals: Vec<[f32; 3]>,
}

impl FlatShaded {
    fn new(positions: &[[f32; 3]], indices: &[u32]) -> Self {
        let mut normals = Vec::with_capacity(indices.len());
        for tri in indices.chunks_exact(3) {
            let p = |k: usize| Vec3::from(positions[tri[k] as usize]);
            let n = (p(1) - p(0)).cross(p(2) - p(0)).try_normalize().unwrap_or(Vec3::Z).to_array();
            normals.extend([n; 3]);
        }
        Self { corners: indices.to_vec(), indices: (0..indices.len() as u32).collect(), normals }
    }

    /// A vertex attribute, one value per corner.
    fn split<T: Copy>(&self, values: &[T]) -> Vec<T> {
        self.corners.iter().map(|&v| values[v as usize]).collect()
    }
}

/// Area-weighted vertex normals (the unnormalised face cross product is twice the area).
pub(crate) fn area_weighted_normals(positions: &[[f32; 3]], indices: &[u32]) -> Vec<[f32; 3]> {
    let mut acc = vec![Vec3::ZERO; positions.len()];
    for tri in indices.chunks_exact(3) {
        let [a, b, c] = [tri[0] as usize, tri[1] as usize, tri[2] as usize];
        let (pa, pb, pc) = (Vec3::from(positions[a]), Vec3::from(positions[b]), Vec3::from(positions[c]));
        let n = (pb - pa).cross(pc - pa);
        if n.is_finite() {
            acc[a] += n;
            acc[b] += n;
            acc[c] += n;
        }
    }
    acc.into_iter().map(|n| n.try_normalize().unwrap_or(Vec3::Z).to_array()).collect()
}

struct MikkGeometry<'a> {
    mesh: &'a Mesh,
    /// The UV set the tangents follow (the normal map's).
    uvs: &'a [[f32; 2]],
    /// The non-degenerate triangles (indices into the mesh's triangle list): MikkTSpace
    /// indexes out of bounds on some degenerate input.
    faces: Vec<usize>,
    corner_tangents: Vec<Option<[f32; 4]>>,
}

impl MikkGeometry<'_> {
    fn vertex(&self, face: usize, vert: usize) -> usize {
        self.mesh.indices[self.faces[face] * 3 + vert] as usize
    }
}

impl mikktspace::Geometry for MikkGeometry<'_> {
    fn num_faces(&self) -> usize {
        self.faces.len()
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.positions[self.vertex(face, vert)]
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.normals[self.vertex(face, vert)]
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        self.uvs[self.vertex(face, vert)]
    }
    fn set_tangent_encoded(&mut self, tangent: [f32; 4], face: usize, vert: usize) {
        if let Some(&f) = self.faces.get(face) {
            if let Some(t) = self.corner_tangents.get_mut(f * 3 + vert) {
                *t = Some(tangent);
            }
        }
    }
}

fn non_degenerate_faces(mesh: &Mesh) -> Vec<usize> {
    mesh.indices
        .chunks_exact(3)
        .enumerate()
        .filter(|(_, t)| {
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                return false;
            }
            let p = |i: u32| Vec3::from(mesh.positions[i as usize]);
            let area = (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0])).length();
            area.is_finite() && area > 0.0
        })
        .map(|(f, _)| f)
        .collect()
}

/// A tangent orthogonal to `n`, for when MikkTSpace has nothing to go on.
fn any_tangent(n: [f32; 3]) -> [f32; 4] {
    let n = Vec3::from(n);
    let t = n.any_orthonormal_vector();
    [t.x, t.y, t.z, 1.0]
}

/// MikkTSpace tangents from TEXCOORD_`uv_set` (the set the normal map reads:
/// `Material::tangent_uv_set`; TEXCOORD_0 when the mesh lacks it). MikkTSpace works per
/// triangle corner; a vertex whose corners disagree is split so that no tangent is
/// averaged away.
pub(crate) fn mikktspace_tangents(mesh: &mut Mesh, uv_set: u32) -> bool {
    let corners = mesh.indices.len();
    let faces = non_degenerate_faces(mesh);
    let uvs = mesh.uv_set(uv_set).unwrap_or(&mesh.uv0);
    let mut geo = MikkGeometry { mesh, uvs, faces, corner_tangents: vec![None; corners] };
    let ok = !geo.faces.is_empty()
        && std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| mikktspace::generate_tangents(&mut geo))).unwrap_or(false);
    let corner_tangents = if ok { geo.corner_tangents } else { vec![None; corners] };
    let vertex_count = mesh.positions.len();
    let mut tangents: Vec<Option<[f32; 4]>> = vec![None; vertex_count];
    {
        let close = |a: &[f32; 4], b: &[f32; 4]| a[3] == b[3] && (0..3).all(|k| (a[k] - b[k]).abs() <= 1e-4);
        let mut splits: Vec<Vec<(usize, [f32; 4])>> = vec![Vec::new(); vertex_count];
        for (c, corner) in corner_tangents.iter().enumerate() {
            let v = mesh.indices[c] as usize;
            let t = match *corner {
                Some(t) if t.iter().all(|x| x.is_finite()) => t,
                _ => match tangents[v] {
                    Some(existing) => existing,
                    None => any_tangent(mesh.normals[v]),
                },
            };
            match &tangents[v] {
                None => tangents[v] = Some(t),
                Some(existing) if close(existing, &t) => {}
                Some(_) => {
                    let new_index = match splits[v].iter().find(|(_, s)| close(s, &t)) {
                        Some((idx, _)) => *idx,
                        None => {
                            let idx = mesh.positions.len();
                            mesh.positions.push(mesh.positions[v]);
                            mesh.normals.push(mesh.normals[v]);
                            mesh.uv0.push(mesh.uv0[v]);
                            if let Some(uv1) = mesh.uv1.as_mut() {
                                uv1.push(uv1[v]);
                            }
                            for uv in &mut mesh.extra_uvs {
                                uv.push(uv[v]);
                            }
                            if let Some(colors) = mesh.colors.as_mut() {
                                colors.push(colors[v]);
                            }
                            tangents.push(Some(t));
                            splits[v].push((idx, t));
                            idx
                        }
                    };
                    mesh.indices[c] = new_index as u32;
                }
            }
        }
    }
    let normals = &mesh.normals;
    mesh.tangents =
        Some(tangents.into_iter().enumerate().map(|(i, t)| t.unwrap_or_else(|| any_tangent(normals[i]))).collect());
    ok
}

/// The one place winding is decided from the determinant (glTF nodes and USD xforms
/// alike): an instance whose transform mirrors (determinant < 0) would show its back
/// faces, so a mesh drawn mirrored has every triangle reversed and its tangents'
/// handedness negated (a mirror flips the bitangent cross(N, T) gives): in place when all
/// its instances mirror, else in a copy that the mirrored instances draw. Returns whether
/// anything changed.
pub(crate) fn flip_mirrored_winding(scene: &mut Scene) -> bool {
    let mirrors: Vec<bool> =
        scene.instances.iter().map(|i| Mat4::from_cols_array_2d(&i.transform).determinant() < 0.0).collect();
    let mut plain_users = vec![false; scene.meshes.len()];
    for (instance, &m) in scene.instances.iter().zip(&mirrors) {
        if !m {
            if let Some(p) = plain_users.get_mut(instance.mesh) {
                *p = true;
            }
        }
    }
    let flip = |m: &mut Mesh| {
        for tri in m.indices.chunks_exact_mut(3) {
            tri.swap(1, 2);
        }
        if let Some(t) = m.tangents.as_mut() {
            t.iter_mut().for_each(|t| t[3] = -t[3]);
        }
    };
    // mesh -> the mesh its mirrored instances draw.
    let mut flipped: std::collections::HashMap<usize, usize> = std::collections::HashMap::new();
    for (i, &m) in mirrors.iter().enumerate() {
        let mesh = scene.instances[i].mesh;
        if !m || mesh >= scene.meshes.len() {
            continue;
        }
        let target = match flipped.get(&mesh) {
            Some(&t) => t,
            None if !plain_users[mesh] => {
                flip(&mut scene.meshes[mesh]);
                flipped.insert(mesh, mesh);
                mesh
            }
            None => {
                let mut copy = scene.meshes[mesh].clone();
                flip(&mut copy);
                copy.name.push_str(" (mirrored)");
                scene.meshes.push(copy);
                flipped.insert(mesh, scene.meshes.len() - 1);
                scene.meshes.len() - 1
            }
        };
        scene.instances[i].mesh = target;
    }
    !flipped.is_empty()
}

fn mat(m: Mat4) -> [[f32; 4]; 4] {
    m.to_cols_array_2d()
}

/// Walks the default scene (or scene 0, or every root node) computing world transforms:
/// an instance per drawn primitive, cameras, directional lights.
pub(crate) fn walk_nodes(
    ctx: &mut Ctx,
    doc: &Document,
    primitive_meshes: &[Vec<Option<usize>>],
    scene: &mut Scene,
) -> Result<(), ImportError> {
    let node_count = doc.nodes().len();
    let roots: Vec<usize> = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(s) => s.nodes().map(|n| n.index()).collect(),
        None => {
            let mut is_child = vec![false; node_count];
            for node in doc.nodes() {
                for c in node.children() {
                    is_child[c.index()] = true;
                }
            }
            (0..node_count).filter(|&i| !is_child[i]).collect()
        }
    };
    let lights = doc
        .extension_value("KHR_lights_punctual")
        .and_then(|v| v.get("lights"))
        .and_then(|v| v.as_array())
        .cloned()
        .unwrap_or_default();

    let nodes: Vec<gltf::Node> = doc.nodes().collect();
    let mut visited = vec![false; node_count];
    let mut stack: Vec<(usize, Mat4)> = roots.iter().rev().map(|&r| (r, Mat4::IDENTITY)).collect();
    while let Some((index, parent)) = stack.pop() {
        if visited[index] {
            ctx.warn(
                "node-revisited",
                format!("/nodes/{index}"),
                format!("node {index} is reached twice (a cycle or a shared child); visited once"),
            );
            continue;
        }
        visited[index] = true;
        let node = &nodes[index];
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if let Some(mesh) = node.mesh() {
            if let Some(slots) = primitive_meshes.get(mesh.index()) {
                for slot in slots.iter().flatten() {
                    scene.instances.push(Instance { mesh: *slot, transform: mat(world) });
                }
            }
        }
        if let Some(camera) = node.camera() {
            let name = camera.name().or(node.name()).map_or_else(|| format!("camera{}", camera.index()), str::to_string);
            let cj = &doc.as_json().cameras[camera.index()];
            let consistent = match cj.type_ {
                gltf::json::validation::Checked::Valid(gltf::json::camera::Type::Perspective) => cj.perspective.is_some(),
                gltf::json::validation::Checked::Valid(gltf::json::camera::Type::Orthographic) => cj.orthographic.is_some(),
                _ => false,
            };
            if !consistent {
                return Err(ctx.invalid(format!(
                    "/cameras/{}: the camera's type has no matching perspective/orthographic object",
                    camera.index()
                )));
            }
            match camera.projection() {
                gltf::camera::Projection::Perspective(p) => scene.cameras.push(Camera {
                    name,
                    transform: mat(world),
                    yfov: p.yfov(),
                    znear: p.znear(),
                    zfar: p.zfar(),
                }),
                gltf::camera::Projection::Orthographic(_) => ctx.warn(
                    "camera-orthographic",
                    format!("/cameras/{}", camera.index()),
                    format!("camera {} (\"{name}\") is orthographic, which is not supported; skipped", camera.index()),
                ),
            }
        }
        if let Some(light_ref) = node.extension_value("KHR_lights_punctual") {
            let pointer = format!("/nodes/{index}/extensions/KHR_lights_punctual");
            let light = light_ref.get("light").and_then(|l| l.as_u64()).and_then(|l| lights.get(l as usize));
            match light {
                None => {
                    return Err(ctx.invalid(format!(
                        "{pointer}: light {} does not exist",
                        light_ref.get("light").map_or("(none)".into(), |v| v.to_string())
                    )));
                }
                Some(l) => {
                    let ty = l.get("type").and_then(|t| t.as_str()).unwrap_or("");
                    let number = |key: &str| l.get(key).and_then(|v| v.as_f64()).map(|v| v as f32).filter(|v| v.is_finite());
                    let spot = l.get("spot");
                    let spot_angle = |key: &str, default: f32| {
                        spot.and_then(|s| s.get(key)).and_then(|v| v.as_f64()).map_or(default, |v| v as f32)
                    };
                    let kind = match ty {
                        "directional" => Some(LightKind::Directional),
                        "point" => Some(LightKind::Point),
                        "spot" => {
                            // The spec: 0 <= inner < outer <= pi/2.
                            let outer = spot_angle("outerConeAngle", std::f32::consts::FRAC_PI_4)
                                .clamp(1e-4, std::f32::consts::FRAC_PI_2);
                            let inner = spot_angle("innerConeAngle", 0.0).clamp(0.0, outer - 1e-4);
                            Some(LightKind::Spot { inner_cone_angle: inner, outer_cone_angle: outer })
                        }
                        _ => None,
                    };
                    // Emission that overflows f32 would be NaN radiance in every lit pixel:
                    // refused, naming the light.
                    let light_index = light_ref.get("light").and_then(|v| v.as_u64()).unwrap_or(0);
                    let light_name = l.get("name").and_then(|n| n.as_str()).unwrap_or_default();
                    for key in ["intensity", "color"] {
                        let values: Vec<f64> = match l.get(key) {
                            Some(serde_json::Value::Array(a)) => a.iter().filter_map(|v| v.as_f64()).collect(),
                            Some(v) => v.as_f64().into_iter().collect(),
                            None => Vec::new(),
                        };
                        if let Some(v) = values.iter().find(|v| !(**v as f32).is_finite()) {
                            return Err(ctx.invalid(format!(
                                "/extensions/KHR_lights_punctual/lights/{light_index} (light \"{light_name}\"): {key} {v} \
                                 is not a finite 32-bit number; a light's emission must be finite"
                            )));
                        }
                    }
                    match kind {
                        Some(kind) => {
                            let color = crate::materials::f32_array::<3>(l.get("color")).unwrap_or([1.0; 3]);
                            let intensity = number("intensity").unwrap_or(1.0).max(0.0);
                            let dir = world.transform_vector3(Vec3::NEG_Z).try_normalize().unwrap_or(Vec3::NEG_Z);
                            scene.lights.push(Light {
                                name: l.get("name").and_then(|n| n.as_str()).unwrap_or_default().to_string(),
                                kind,
                                color,
                                intensity,
                                position: world.transform_point3(Vec3::ZERO).to_array(),
                                direction: dir.to_array(),
                                range: number("range").filter(|r| *r > 0.0),
                            });
                        }
                        None => ctx.warn(
                            "light-unsupported",
                            pointer,
                            format!("light type {ty:?} is not one of directional, point, spot; skipped"),
                        ),
                    }
                }
            }
        }
        for child in node.children().collect::<Vec<_>>().into_iter().rev() {
            stack.push((child.index(), world));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_weighted_normals_weigh_faces_by_area() {
        // Vertex 0 shared by a big triangle in XY (area 50, +Z) and a small one in XZ (area 0.5).
        let positions = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 1.0]];
        let n0 = Vec3::from(area_weighted_normals(&positions, &[0, 1, 2, 0, 3, 1])[0]);
        let small = Vec3::Z.cross(Vec3::new(10.0, 0.0, 0.0));
        let expected = (Vec3::new(0.0, 0.0, 100.0) + small).normalize();
        assert!((n0 - expected).length() < 1e-5, "{n0} vs {expected}");
    }
}
