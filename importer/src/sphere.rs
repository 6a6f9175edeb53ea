//! The one UV sphere: the native importer's preview sphere and the sample generator's
//! (`cargo xtask generate-samples`). Byte-identical on every platform: only IEEE-exact
//! arithmetic, with the sine and cosine as a local series rather than the platform's libm,
//! because the checked-in samples must come out the same wherever they are generated.

use lacquer_schema::Mesh;

const PI: f64 = std::f64::consts::PI;

fn reduce(x: f64) -> f64 {
    let mut x = x % (2.0 * PI);
    if x > PI {
        x -= 2.0 * PI;
    } else if x < -PI {
        x += 2.0 * PI;
    }
    x
}

/// sin(x): a Taylor series after reduction to [-pi, pi], only + - * /.
pub fn det_sin(x: f64) -> f64 {
    let x = reduce(x);
    let (mut term, mut sum) = (x, x);
    for n in 1..30 {
        let k = (2 * n) as f64;
        term *= -x * x / (k * (k + 1.0));
        sum += term;
    }
    sum
}

/// cos(x), as [`det_sin`].
pub fn det_cos(x: f64) -> f64 {
    let x = reduce(x);
    let (mut term, mut sum) = (1.0, 1.0);
    for n in 1..30 {
        let k = (2 * n) as f64;
        term *= -x * x / ((k - 1.0) * k);
        sum += term;
    }
    sum
}

/// A UV sphere centred at the origin: `segments` around Y, `rings` from +Y to -Y.
/// u runs 0..`u_scale` left to right seen from +Z (from +X, the seam, round through -Z),
/// v 0..1 from the top pole down; triangles wind counter-clockwise seen from outside; no
/// degenerate pole triangles. Tangents (glTF's: xyz along increasing u, w = 1, so the
/// bitangent, normal x tangent, points up the texture, towards decreasing v) are always
/// given; positions and normals are computed in f64 and rounded once.
pub fn uv_sphere(radius: f64, segments: u32, rings: u32, u_scale: f64) -> Mesh {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut uv0 = Vec::new();
    let mut tangents = Vec::new();
    let mut indices = Vec::new();
    for i in 0..=rings {
        let theta = PI * i as f64 / rings as f64;
        let (st, ct) = if i == 0 {
            (0.0, 1.0)
        } else if i == rings {
            (0.0, -1.0)
        } else {
            (det_sin(theta), det_cos(theta))
        };
        for j in 0..=segments {
            let phi = 2.0 * PI * j as f64 / segments as f64;
            let (sp, cp) = if j == segments { (0.0, 1.0) } else { (det_sin(phi), det_cos(phi)) };
            let n = [st * cp, ct, -st * sp];
            normals.push([n[0] as f32, n[1] as f32, n[2] as f32]);
            positions.push([(radius * n[0]) as f32, (radius * n[1]) as f32, (radius * n[2]) as f32]);
            uv0.push([(u_scale * j as f64 / segments as f64) as f32, (i as f64 / rings as f64) as f32]);
            // d(position)/d(phi), normalised: also defined at the poles.
            tangents.push([-sp as f32, 0.0, -cp as f32, 1.0]);
        }
    }
    let row = segments + 1;
    for i in 0..rings {
        for j in 0..segments {
            let a = i * row + j;
            let b = a + row;
            if i != 0 {
                indices.extend([a, b, a + 1]);
            }
            if i != rings - 1 {
                indices.extend([a + 1, b, b + 1]);
            }
        }
    }
    Mesh { positions, normals, uv0, tangents: Some(tangents), indices, ..Default::default() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trig_matches_libm_closely() {
        for i in -100..=100 {
            let x = i as f64 * 0.07;
            assert!((det_sin(x) - x.sin()).abs() < 1e-13, "{x}");
            assert!((det_cos(x) - x.cos()).abs() < 1e-13, "{x}");
        }
    }

    #[test]
    fn sphere_winds_outwards_and_has_no_degenerate_triangles() {
        let m = uv_sphere(0.4, 32, 16, 1.0);
        assert_eq!(m.indices.len(), (2 * 32 * 16 - 2 * 32) * 3, "no pole triangles");
        for t in m.indices.chunks(3) {
            let p = [t[0], t[1], t[2]].map(|i| glam::Vec3::from(m.positions[i as usize]));
            let n = (p[1] - p[0]).cross(p[2] - p[0]);
            assert!(n.length() > 1e-6, "degenerate triangle {t:?}");
            assert!(n.dot(p[0] + p[1] + p[2]) > 0.0, "triangle {t:?} faces inwards");
        }
        for (p, n) in m.positions.iter().zip(&m.normals) {
            let len = glam::Vec3::from(*n).length();
            assert!((len - 1.0).abs() < 1e-5);
            assert!((glam::Vec3::from(*p) - glam::Vec3::from(*n) * 0.4).length() < 1e-5);
        }
    }

    #[test]
    fn tangents_run_along_u_and_the_bitangent_up_the_texture() {
        let m = uv_sphere(0.4, 32, 16, 1.0);
        let row = 33;
        for (k, ((t, n), p)) in m.tangents.as_ref().unwrap().iter().zip(&m.normals).zip(&m.positions).enumerate() {
            let (t3, n) = (glam::Vec3::new(t[0], t[1], t[2]), glam::Vec3::from(*n));
            assert!((t3.length() - 1.0).abs() < 1e-6 && t3.dot(n).abs() < 1e-6 && t[3] == 1.0, "{k}");
            // Along increasing u: towards the next vertex of the ring (away from the poles).
            let (i, j) = (k / row, k % row);
            if i != 0 && i != 16 && j < 32 {
                let next = glam::Vec3::from(m.positions[k + 1]) - glam::Vec3::from(*p);
                assert!(next.dot(t3) > 0.0, "{k}");
            }
            // normal x tangent points towards +Y (decreasing v), or is the pole's own.
            if i != 0 && i != 16 {
                assert!(n.cross(t3).y > 0.0, "{k}");
            }
        }
    }
}
