//! UsdGeom.Mesh arrays onto triangle-list `Mesh`es: validation, fan triangulation of
//! n-gons, primvar interpolations (constant, uniform, vertex, varying, faceVarying; indexed
//! or not) flattened, GeomSubsets split into their own meshes, v flipped to glTF's origin.

use glam::Vec3;
use lacquer_schema::Mesh;

/// A primvar's values with how they map onto the mesh.
pub(crate) struct Primvar<'a, const K: usize> {
    pub name: &'static str,
    pub interpolation: Interp,
    pub values: &'a [[f32; K]],
    pub indices: Option<&'a [i32]>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Interp {
    Constant,
    Uniform,
    Vertex,
    FaceVarying,
}

impl Interp {
    pub fn parse(s: &str) -> Option<Interp> {
        Some(match s {
            "constant" => Interp::Constant,
            "uniform" => Interp::Uniform,
            "vertex" | "varying" => Interp::Vertex,
            "faceVarying" => Interp::FaceVarying,
            _ => return None,
        })
    }
}

pub(crate) struct Topology<'a> {
    pub points: &'a [[f32; 3]],
    pub counts: &'a [i32],
    pub indices: &'a [i32],
    pub left_handed: bool,
}

/// Checks the topology; Err names the first problem.
pub(crate) fn check_topology(t: &Topology) -> Result<(), String> {
    let mut sum: usize = 0;
    for (f, &c) in t.counts.iter().enumerate() {
        if c < 0 {
            return Err(format!("faceVertexCounts[{f}] is {c}"));
        }
        sum += c as usize;
    }
    if sum != t.indices.len() {
        return Err(format!("faceVertexCounts add up to {sum} but faceVertexIndices has {} entries", t.indices.len()));
    }
    let n = t.points.len();
    if let Some((i, &ix)) = t.indices.iter().enumerate().find(|(_, &ix)| ix < 0 || ix as usize >= n) {
        return Err(format!("faceVertexIndices[{i}] is {ix} but there are {n} points"));
    }
    if let Some((i, p)) = t.points.iter().enumerate().find(|(_, p)| p.iter().any(|c| !c.is_finite())) {
        return Err(format!("points[{i}] is not finite ({p:?})"));
    }
    Ok(())
}

/// How many elements a primvar of `interp` needs; Err when it has too few.
pub(crate) fn check_primvar<const K: usize>(pv: &Primvar<K>, t: &Topology) -> Result<(), String> {
    let needed = match pv.interpolation {
        Interp::Constant => 1,
        Interp::Uniform => t.counts.len(),
        Interp::Vertex => t.points.len(),
        Interp::FaceVarying => t.indices.len(),
    };
    let have = pv.indices.map_or(pv.values.len(), |i| i.len());
    if have < needed {
        return Err(format!(
            "{} has {have} {} for {:?} interpolation, which needs {needed}",
            pv.name,
            if pv.indices.is_some() { "indices" } else { "values" },
            pv.interpolation
        ));
    }
    if let Some(idx) = pv.indices {
        let n = pv.values.len();
        if let Some((i, &v)) = idx.iter().enumerate().find(|(_, &v)| v < 0 || v as usize >= n) {
            return Err(format!("{} indices[{i}] is {v} but there are {n} values", pv.name));
        }
    }
    if let Some((i, v)) = pv.values.iter().enumerate().find(|(_, v)| v.iter().any(|c| !c.is_finite())) {
        return Err(format!("{} value {i} is not finite ({v:?})", pv.name));
    }
    Ok(())
}

/// The index of the value a corner reads (after interpolation and the primvar's indices).
#[inline]
fn element<const K: usize>(pv: &Primvar<K>, face: usize, corner: usize, point: usize) -> u32 {
    let e = match pv.interpolation {
        Interp::Constant => 0,
        Interp::Uniform => face,
        Interp::Vertex => point,
        Interp::FaceVarying => corner,
    };
    match pv.indices {
        Some(idx) => idx[e] as u32,
        None => e as u32,
    }
}

#[inline]
fn fetch<const K: usize>(pv: &Primvar<K>, face: usize, corner: usize, point: usize) -> [f32; K] {
    pv.values[element(pv, face, corner, point) as usize]
}

/// One group of faces with its material (a GeomSubset, or the faces no subset takes).
pub(crate) struct Group {
    pub name: String,
    pub material: Option<usize>,
}

/// The polygon's normal by Newell's method (robust for non-planar and concave polygons;
/// its length is twice the projected area).
fn newell_normal(c: usize, point: impl Fn(usize) -> Vec3) -> Vec3 {
    (0..c).fold(Vec3::ZERO, |n, k| {
        let (p, q) = (point(k), point((k + 1) % c));
        n + Vec3::new((p.y - q.y) * (p.z + q.z), (p.z - q.z) * (p.x + q.x), (p.x - q.x) * (p.y + q.y))
    })
}

/// Every corner turns the same way about the polygon's normal: a fan triangulates it.
fn is_convex(c: usize, point: impl Fn(usize) -> Vec3 + Copy) -> bool {
    let n = newell_normal(c, point);
    (0..c).all(|k| {
        let (prev, p, next) = (point((k + c - 1) % c), point(k), point((k + 1) % c));
        (p - prev).cross(next - p).dot(n) >= 0.0
    })
}

/// A concave polygon's triangles (corner numbers, wound as the polygon): ear clipping
/// (earcutr) in the polygon's plane; earcut leaves out the zero-area triangles of
/// collinear corners. A polygon it cannot triangulate at all (degenerate) falls back to
/// the fan.
fn ear_clip(c: usize, point: impl Fn(usize) -> Vec3 + Copy) -> Vec<[usize; 3]> {
    let n = newell_normal(c, point);
    let fan = || (1..c - 1).map(|k| [0, k, k + 1]).collect();
    let Some(n) = n.try_normalize() else { return fan() };
    // A basis of the plane, (u, v, n) right-handed, so the projection keeps the winding.
    let u = n.any_orthonormal_vector();
    let v = n.cross(u);
    let flat: Vec<f64> = (0..c).flat_map(|k| [f64::from(point(k).dot(u)), f64::from(point(k).dot(v))]).collect();
    match earcutr::earcut(&flat, &[], 2) {
        Ok(tris) if !tris.is_empty() => tris
            .chunks_exact(3)
            .map(|t| {
                // Earcut's own orientation may differ: keep the polygon's.
                let (a, b, cc) = (t[0], t[1], t[2]);
                if (point(b) - point(a)).cross(point(cc) - point(a)).dot(n) < 0.0 {
                    [a, cc, b]
                } else {
                    [a, b, cc]
                }
            })
            .collect(),
        _ => fan(),
    }
}

/// Builds one `Mesh` per non-empty group. `face_group[f]` is f's group index.
#[allow(clippy::too_many_arguments)]
pub(crate) fn build(
    t: &Topology,
    normals: Option<&Primvar<3>>,
    uvs: &[Primvar<2>],
    face_group: Option<&[u32]>,
    groups: &[Group],
    skipped_faces: &mut usize,
) -> Vec<Mesh> {
    let per_point = normals.is_none_or(|n| n.interpolation != Interp::FaceVarying && n.interpolation != Interp::Uniform)
        && uvs.iter().all(|u| u.interpolation != Interp::FaceVarying && u.interpolation != Interp::Uniform);
    // Triangles per group (as corner numbers), on a second thread while this one builds the
    // vertices: the two only meet in the index buffer.
    #[allow(clippy::type_complexity)]
    let ((mut tris, skipped), (positions, vnormals, vuv0, vuv1, corner_to_vertex, vertex_point)): (
        (Vec<Vec<u32>>, usize),
        (Vec<[f32; 3]>, Option<Vec<[f32; 3]>>, Vec<[f32; 2]>, Option<Vec<[f32; 2]>>, Vec<u32>, Option<Vec<u32>>),
    ) = std::thread::scope(|scope| {
        let triangulate = scope.spawn(|| {
            let mut skipped = 0usize;
            let mut tris: Vec<Vec<u32>> = vec![Vec::new(); groups.len().max(1)];
            if let [only] = tris.as_mut_slice() {
                only.reserve(t.indices.len().saturating_sub(2 * t.counts.len()) * 3);
            }
            let mut offset = 0usize;
            for (f, &c) in t.counts.iter().enumerate() {
                let c = c as usize;
                if c < 3 {
                    skipped += 1;
                    offset += c;
                    continue;
                }
                let g = face_group.map_or(0, |fg| fg[f] as usize);
                let out = &mut tris[g];
                let o = offset as u32;
                let corners = &t.indices[offset..offset + c];
                let point = |k: usize| t.points.get(corners[k] as usize).map_or(Vec3::ZERO, |p| Vec3::from(*p));
                let emit = |out: &mut Vec<u32>, a: usize, b: usize, cc: usize| {
                    let (a, b, cc) = (o + a as u32, o + b as u32, o + cc as u32);
                    if t.left_handed {
                        out.extend([a, cc, b]);
                    } else {
                        out.extend([a, b, cc]);
                    }
                };
                if c == 3 || is_convex(c, point) {
                    // The fast path: a fan.
                    for k in 1..c - 1 {
                        emit(out, 0, k, k + 1);
                    }
                } else {
                    for [a, b, cc] in ear_clip(c, point) {
                        emit(out, a, b, cc);
                    }
                }
                offset += c;
            }
            (tris, skipped)
        });
        // Vertex attributes, either per point (indices through faceVertexIndices) or per corner.
        let positions: Vec<[f32; 3]>;
        let vnormals: Option<Vec<[f32; 3]>>;
        let vuv0: Vec<[f32; 2]>;
        let vuv1: Option<Vec<[f32; 2]>>;
        let corner_to_vertex: Vec<u32>;
        // Per corner: each vertex's point (None: the vertices are the points).
        let vertex_point: Option<Vec<u32>>;
        let flip = |uv: [f32; 2]| [uv[0], 1.0 - uv[1]];
        if per_point {
            positions = t.points.to_vec();
            vnormals = normals.map(|n| (0..t.points.len()).map(|p| fetch(n, 0, 0, p)).collect());
            vuv0 = match uvs.first() {
                Some(u) => (0..t.points.len()).map(|p| flip(fetch(u, 0, 0, p))).collect(),
                None => vec![[0.0; 2]; t.points.len()],
            };
            vuv1 = uvs.get(1).map(|u| (0..t.points.len()).map(|p| flip(fetch(u, 0, 0, p))).collect());
            corner_to_vertex = t.indices.iter().map(|&i| i as u32).collect();
            vertex_point = None;
        } else {
            // One vertex per distinct (point, normal value, uv0 value, uv1 value): corners that
            // agree share it (an indexed faceVarying st splits only along its seams). Corners of
            // a point are found through a chain per point, no hashing.
            let n = t.indices.len();
            let np = t.points.len();
            let mut head = vec![u32::MAX; np];
            let mut next: Vec<u32> = Vec::with_capacity(np + np / 4);
            let mut keys: Vec<[u32; 3]> = Vec::with_capacity(np + np / 4);
            let mut vpoint: Vec<u32> = Vec::with_capacity(np + np / 4);
            let mut c2v = Vec::with_capacity(n);
            let mut corner = 0usize;
            for (f, &count) in t.counts.iter().enumerate() {
                for _ in 0..count {
                    let p = t.indices[corner] as usize;
                    let key = [
                        normals.map_or(0, |pv| element(pv, f, corner, p)),
                        uvs.first().map_or(0, |pv| element(pv, f, corner, p)),
                        uvs.get(1).map_or(0, |pv| element(pv, f, corner, p)),
                    ];
                    let mut v = head[p];
                    while v != u32::MAX && keys[v as usize] != key {
                        v = next[v as usize];
                    }
                    if v == u32::MAX {
                        v = keys.len() as u32;
                        keys.push(key);
                        vpoint.push(p as u32);
                        next.push(head[p]);
                        head[p] = v;
                    }
                    c2v.push(v);
                    corner += 1;
                }
            }
            positions = vpoint.iter().map(|&p| t.points[p as usize]).collect();
            vnormals = normals.map(|pv| keys.iter().map(|k| pv.values[k[0] as usize]).collect());
            vuv0 = match uvs.first() {
                Some(pv) => keys.iter().map(|k| flip(pv.values[k[1] as usize])).collect(),
                None => vec![[0.0; 2]; keys.len()],
            };
            vuv1 = uvs.get(1).map(|pv| keys.iter().map(|k| flip(pv.values[k[2] as usize])).collect());
            corner_to_vertex = c2v;
            vertex_point = Some(vpoint);
        }
        let (tris, skipped) = triangulate.join().unwrap_or_else(|p| std::panic::resume_unwind(p));
        ((tris, skipped), (positions, vnormals, vuv0, vuv1, corner_to_vertex, vertex_point))
    });
    *skipped_faces += skipped;
    // Normals when none are authored: smooth, area-weighted over the points, so that
    // per-corner vertices of one point agree.
    let vnormals = match vnormals {
        Some(n) => n,
        None => {
            let all: Vec<u32> = tris.iter().flatten().map(|&c| t.indices[c as usize] as u32).collect();
            let point_normals = crate::geometry::area_weighted_normals(t.points, &all);
            match &vertex_point {
                None => point_normals,
                Some(vp) => vp.iter().map(|&p| point_normals[p as usize]).collect(),
            }
        }
    };
    let vnormals: Vec<[f32; 3]> =
        vnormals.into_iter().map(|n| Vec3::from(n).try_normalize().unwrap_or(Vec3::Y).to_array()).collect();

    let mut out = Vec::new();
    if tris.len() == 1 {
        // One group: the vertex arrays move into the mesh as they are.
        let corners = tris.pop().unwrap_or_default();
        if corners.is_empty() {
            return out;
        }
        let indices: Vec<u32> = corners.iter().map(|&c| corner_to_vertex[c as usize]).collect();
        let (name, material) = groups.first().map_or((String::new(), None), |gr| (gr.name.clone(), gr.material));
        out.push(Mesh { name, positions, normals: vnormals, uv0: vuv0, uv1: vuv1, indices, material, ..Default::default() });
        return out;
    }
    for (g, corners) in tris.into_iter().enumerate() {
        if corners.is_empty() {
            continue;
        }
        let indices: Vec<u32> = corners.iter().map(|&c| corner_to_vertex[c as usize]).collect();
        let (name, material) = groups.get(g).map_or((String::new(), None), |gr| (gr.name.clone(), gr.material));
        // Compact: only the vertices this group uses.
        let mut remap = vec![u32::MAX; positions.len()];
        let mut m = Mesh { name, material, ..Default::default() };
        let mut uv1 = vuv1.as_ref().map(|_| Vec::new());
        m.indices = indices
            .iter()
            .map(|&v| {
                let slot = &mut remap[v as usize];
                if *slot == u32::MAX {
                    *slot = m.positions.len() as u32;
                    m.positions.push(positions[v as usize]);
                    m.normals.push(vnormals[v as usize]);
                    m.uv0.push(vuv0[v as usize]);
                    if let (Some(dst), Some(src)) = (uv1.as_mut(), vuv1.as_ref()) {
                        dst.push(src[v as usize]);
                    }
                }
                *slot
            })
            .collect();
        m.uv1 = uv1;
        out.push(m);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad_and_pentagon() -> (Vec<[f32; 3]>, Vec<i32>, Vec<i32>) {
        let pts = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [2.0, 0.0, 0.0],
            [2.5, 0.5, 0.0],
            [2.0, 1.0, 0.0],
        ];
        (pts, vec![4, 5], vec![0, 1, 2, 3, 1, 4, 5, 6, 2])
    }

    #[test]
    fn fans_ngons_and_flattens_face_varying_indexed() {
        let (pts, counts, idx) = quad_and_pentagon();
        let t = Topology { points: &pts, counts: &counts, indices: &idx, left_handed: false };
        check_topology(&t).unwrap();
        let st_vals = [[0.0, 0.0], [1.0, 1.0]];
        let st_idx = [0, 1, 0, 1, 0, 1, 0, 1, 0];
        let st = Primvar { name: "st", interpolation: Interp::FaceVarying, values: &st_vals, indices: Some(&st_idx) };
        check_primvar(&st, &t).unwrap();
        let mut skipped = 0;
        let meshes =
            build(&t, None, std::slice::from_ref(&st), None, &[Group { name: "m".into(), material: Some(3) }], &mut skipped);
        assert_eq!(meshes.len(), 1);
        let m = &meshes[0];
        assert_eq!(m.indices.len(), (2 + 3) * 3, "a quad is 2 triangles, a pentagon 3");
        assert_eq!(m.positions.len(), 8, "per distinct (point, st): corner 8 shares corner 2's vertex");
        assert_eq!(m.uv0[1], [1.0, 0.0], "v flipped: (1, 1) -> (1, 0)");
        assert_eq!(m.uv0[2], [0.0, 1.0]);
        assert_eq!(&m.indices[..6], &[0, 1, 2, 0, 2, 3]);
        assert_eq!(&m.indices[6..9], &[4, 5, 6]);
        assert!(m.normals.iter().all(|n| (n[2] - 1.0).abs() < 1e-6), "flat +Z normals");
        assert_eq!(m.material, Some(3));
    }

    #[test]
    fn concave_ngons_are_ear_clipped_in_their_plane_and_convex_ones_fanned() {
        // An L (area 3) starting at a corner that a fan would cut across the notch from,
        // tilted out of every axis plane; then the same left-handed.
        let l = [[2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0], [0.0, 0.0], [2.0, 0.0]];
        let tilt = glam::Mat3::from_rotation_x(0.7) * glam::Mat3::from_rotation_y(0.4);
        let pts: Vec<[f32; 3]> = l.iter().map(|p| (tilt * Vec3::new(p[0], p[1], 0.0)).to_array()).collect();
        let normal = tilt * Vec3::Z;
        let (counts, idx) = (vec![6], vec![0, 1, 2, 3, 4, 5]);
        for left_handed in [false, true] {
            let t = Topology { points: &pts, counts: &counts, indices: &idx, left_handed };
            let meshes = build(&t, None, &[], None, &[Group { name: "l".into(), material: None }], &mut 0);
            let m = &meshes[0];
            assert_eq!(m.indices.len(), 4 * 3);
            let mut area = 0.0;
            for tri in m.indices.chunks_exact(3) {
                let p = |k: usize| Vec3::from(m.positions[tri[k] as usize]);
                let signed = (p(1) - p(0)).cross(p(2) - p(0)).dot(normal) / 2.0;
                assert!(
                    if left_handed { signed < 0.0 } else { signed > 0.0 },
                    "a triangle wound against the polygon: {tri:?}"
                );
                area += signed.abs();
                // No triangle covers the notch [1, 2] x [1, 2].
                let c = tilt.inverse() * ((p(0) + p(1) + p(2)) / 3.0);
                assert!(!(c.x > 1.0 && c.y > 1.0), "a triangle in the notch: {c}");
            }
            assert!((area - 3.0).abs() < 1e-5, "{area}");
        }
        // A convex pentagon keeps the fan.
        let (pts, counts, idx) = quad_and_pentagon();
        let t = Topology { points: &pts, counts: &counts, indices: &idx, left_handed: false };
        let m = &build(&t, None, &[], None, &[Group { name: "m".into(), material: None }], &mut 0)[0];
        assert_eq!(&m.indices[6..], &[1, 4, 5, 1, 5, 6, 1, 6, 2]);
    }

    #[test]
    fn left_handed_reverses_winding_and_subsets_split() {
        let (pts, counts, idx) = quad_and_pentagon();
        let t = Topology { points: &pts, counts: &counts, indices: &idx, left_handed: true };
        let groups = [Group { name: "rest".into(), material: Some(0) }, Group { name: "pent".into(), material: Some(1) }];
        let mut skipped = 0;
        let meshes = build(&t, None, &[], Some(&[0, 1]), &groups, &mut skipped);
        assert_eq!(meshes.len(), 2);
        // Corners 0, 2, 1 then 0, 3, 2 (reversed), renumbered in first-use order.
        assert_eq!(meshes[0].indices, vec![0, 1, 2, 0, 3, 1]);
        assert_eq!(meshes[0].positions[1], pts[2]);
        assert_eq!(meshes[0].positions.len(), 4, "compacted to the quad's points");
        assert_eq!(meshes[1].indices.len(), 9);
        assert_eq!(meshes[1].positions.len(), 5);
        assert_eq!(meshes[1].material, Some(1));
        assert!(meshes[0].normals.iter().all(|n| n[2] < -0.99), "left-handed: -Z is the front");
    }

    #[test]
    fn bad_topology_is_named() {
        let pts = [[0.0f32; 3]; 3];
        let t = Topology { points: &pts, counts: &[3], indices: &[0, 1, 7], left_handed: false };
        assert_eq!(check_topology(&t).unwrap_err(), "faceVertexIndices[2] is 7 but there are 3 points");
        let t = Topology { points: &pts, counts: &[4], indices: &[0, 1, 2], left_handed: false };
        assert!(check_topology(&t).unwrap_err().contains("add up to 4"));
        let t = Topology { points: &pts, counts: &[3], indices: &[0, 1, 2], left_handed: false };
        let n = [[0.0f32, 0.0, 1.0]];
        let pv = Primvar { name: "normals", interpolation: Interp::Vertex, values: &n, indices: None };
        assert!(check_primvar(&pv, &t).unwrap_err().contains("needs 3"));
    }
}
