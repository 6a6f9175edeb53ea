//! The scene's triangles in world space, a BVH over them (obvhs), ray casts and the
//! attributes of a hit.

use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};
use glam34::Vec3A;
use lacquer_schema::{AlphaMode, Scene};
use obvhs::bvh2::Bvh2;

use crate::material::{MaterialTable, TextureSet};

pub struct Vertex {
    pub p: Vec3,
    pub n: Vec3,
    pub uv0: Vec2,
    pub uv1: Vec2,
    pub t: Vec4,
}

pub struct Tri {
    pub v: [u32; 3],
    /// Index into `MaterialTable`.
    pub material: usize,
}

pub struct Geometry {
    pub vertices: Vec<Vertex>,
    pub tris: Vec<Tri>,
    bvh: Bvh2,
    /// Scene scale: ray offsets are relative to it.
    pub radius: f32,
}

pub struct Hit {
    pub t: f32,
    pub tri: usize,
    pub b: Vec3,
}

/// Where a ray met a surface, with the interpolated attributes.
pub struct SurfacePoint {
    pub p: Vec3,
    /// Geometric normal of the triangle (its winding), unit.
    pub ng: Vec3,
    /// Interpolated vertex normal, unit, on the same side as `ng`.
    pub n: Vec3,
    pub uv0: Vec2,
    pub uv1: Vec2,
    pub tangent: Vec4,
    pub material: usize,
}

fn v3(v: Vec3) -> Vec3A {
    Vec3A::new(v.x, v.y, v.z)
}

impl Geometry {
    pub fn new(scene: &Scene, materials: &MaterialTable) -> Self {
        let mut vertices = Vec::new();
        let mut tris = Vec::new();
        for inst in &scene.instances {
            let Some(mesh) = scene.meshes.get(inst.mesh) else {
                continue;
            };
            let model = Mat4::from_cols_array_2d(&inst.transform);
            let normal_m = Mat3::from_mat4(model).inverse().transpose();
            let base = vertices.len() as u32;
            for i in 0..mesh.positions.len() {
                let n = normal_m * Vec3::from(mesh.normals.get(i).copied().unwrap_or([0.0, 1.0, 0.0]));
                let t = mesh.tangents.as_ref().and_then(|t| t.get(i).copied()).unwrap_or_default();
                let tw = model.transform_vector3(Vec3::new(t[0], t[1], t[2]));
                vertices.push(Vertex {
                    p: model.transform_point3(Vec3::from(mesh.positions[i])),
                    n: n.normalize_or(Vec3::Y),
                    uv0: Vec2::from(mesh.uv0.get(i).copied().unwrap_or_default()),
                    uv1: Vec2::from(mesh.uv1.as_ref().and_then(|u| u.get(i).copied()).unwrap_or_default()),
                    t: tw.extend(t[3]),
                });
            }
            let material = materials.index_for_mesh(mesh.material);
            for c in mesh.indices.chunks_exact(3) {
                let n = mesh.positions.len() as u32;
                if c.iter().all(|&i| i < n) {
                    tris.push(Tri { v: [base + c[0], base + c[1], base + c[2]], material });
                }
            }
        }
        let tri_list: Vec<obvhs::triangle::Triangle> = tris
            .iter()
            .map(|t| obvhs::triangle::Triangle {
                v0: v3(vertices[t.v[0] as usize].p),
                v1: v3(vertices[t.v[1] as usize].p),
                v2: v3(vertices[t.v[2] as usize].p),
            })
            .collect();
        let bvh = obvhs::bvh2::builder::build_bvh2_from_tris(
            &tri_list,
            obvhs::BvhBuildParams::medium_build(),
            &mut std::time::Duration::default(),
        );
        let (lo, hi) = scene.bounds().unwrap_or(([0.0; 3], [0.0; 3]));
        let radius = (Vec3::from(hi) - Vec3::from(lo)).length().max(1e-3) * 0.5;
        Geometry { vertices, tris, bvh, radius }
    }

    fn intersect_tri(&self, i: usize, o: Vec3, d: Vec3) -> Option<(f32, Vec3)> {
        let t = &self.tris[i];
        let (a, b, c) = (self.vertices[t.v[0] as usize].p, self.vertices[t.v[1] as usize].p, self.vertices[t.v[2] as usize].p);
        let e1 = b - a;
        let e2 = c - a;
        let pv = d.cross(e2);
        let det = e1.dot(pv);
        if det.abs() < 1e-20 {
            return None;
        }
        let inv = 1.0 / det;
        let tv = o - a;
        let u = tv.dot(pv) * inv;
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let q = tv.cross(e1);
        let v = d.dot(q) * inv;
        if v < 0.0 || u + v > 1.0 {
            return None;
        }
        let tt = e2.dot(q) * inv;
        (tt > 0.0).then_some((tt, Vec3::new(1.0 - u - v, u, v)))
    }

    /// The nearest hit along `o + t d`, t in (0, tmax), skipping what `skip` says is not
    /// there (alpha-masked texels, culled back faces).
    pub fn cast(&self, o: Vec3, d: Vec3, tmax: f32, skip: &impl Fn(usize, Vec3, Vec3) -> bool) -> Option<Hit> {
        let ray = obvhs::ray::Ray::new(v3(o), v3(d), 0.0, tmax);
        let mut best: Option<Hit> = None;
        let mut hit = obvhs::ray::RayHit::none();
        self.bvh.ray_traverse(ray, &mut hit, |r, id| {
            let tri = self.bvh.primitive_indices[id] as usize;
            match self.intersect_tri(tri, o, d) {
                Some((t, b)) if t < r.tmax && !skip(tri, b, d) => {
                    best = Some(Hit { t, tri, b });
                    t
                }
                _ => f32::INFINITY,
            }
        });
        best
    }

    pub fn surface(&self, hit: &Hit) -> SurfacePoint {
        let t = &self.tris[hit.tri];
        let [a, b, c] = t.v.map(|i| &self.vertices[i as usize]);
        let w = hit.b;
        let p = a.p * w.x + b.p * w.y + c.p * w.z;
        let ng = (b.p - a.p).cross(c.p - a.p).normalize_or(Vec3::Y);
        let mut n = (a.n * w.x + b.n * w.y + c.n * w.z).normalize_or(ng);
        if n.dot(ng) < 0.0 {
            n = -n;
        }
        SurfacePoint {
            p,
            ng,
            n,
            uv0: a.uv0 * w.x + b.uv0 * w.y + c.uv0 * w.z,
            uv1: a.uv1 * w.x + b.uv1 * w.y + c.uv1 * w.z,
            tangent: a.t * w.x + b.t * w.y + c.t * w.z,
            material: t.material,
        }
    }
}

/// Whether a hit on triangle `tri` at barycentrics `b` from a ray along `d` is not there
/// for the renderer: an alpha-masked texel, or a back face of a single-sided surface
/// that does not transmit (the real-time path culls those; transmissive surfaces keep
/// their back faces, which close their volumes).
pub fn invisible(geo: &Geometry, materials: &MaterialTable, textures: &TextureSet, tri: usize, b: Vec3, d: Vec3) -> bool {
    let t = &geo.tris[tri];
    let m = &materials.materials[t.material];
    let [va, vb, vc] = t.v.map(|i| &geo.vertices[i as usize]);
    let ng = (vb.p - va.p).cross(vc.p - va.p);
    if ng.dot(d) > 0.0 && !m.double_sided && !materials.transmits[t.material] {
        return true;
    }
    if let AlphaMode::Mask { cutoff } = m.alpha {
        let uv0 = va.uv0 * b.x + vb.uv0 * b.y + vc.uv0 * b.z;
        let uv1 = va.uv1 * b.x + vb.uv1 * b.y + vc.uv1 * b.z;
        let substrate = m.layers.last().expect("materials have layers");
        return textures.scalar(&substrate.macro_.density, uv0, uv1) < cutoff;
    }
    false
}
