//! The turntable camera: an orbit around the scene's bounds. One definition for every
//! renderer of a scene (the real-time path and the reference), so both see the same frame.

use glam::{Mat4, Vec3};

#[derive(Clone, Copy, Debug)]
pub struct View {
    pub view_proj: Mat4,
    pub position: Vec3,
    /// The projection's vertical scale, 1 / tan(fov / 2).
    pub projection_y_scale: f32,
}

/// Vertical field of view of the turntable camera.
const FOV_Y: f32 = 0.6981317; // 40 degrees
/// Elevation above the bounds' centre.
const ELEVATION: f32 = 0.2617994; // 15 degrees

/// Frame `n` of `frames`: the camera orbits the Y axis through the bounds' centre,
/// starting on +Z, far enough that the bounding sphere fits the narrower field of view.
/// Depends only on (bounds, n, frames, aspect), so any subset of frames renders the same
/// pictures as a full run.
pub fn turntable_view(bounds: ([f32; 3], [f32; 3]), n: u32, frames: u32, aspect: f32) -> View {
    let lo = Vec3::from(bounds.0);
    let hi = Vec3::from(bounds.1);
    let center = (lo + hi) * 0.5;
    let radius = ((hi - lo).length() * 0.5).max(1e-3);
    let half_v = FOV_Y * 0.5;
    let half_fov = half_v.min((half_v.tan() * aspect.max(1e-3)).atan());
    let distance = radius / half_fov.sin() * 1.05;
    let angle = std::f32::consts::TAU * n as f32 / frames.max(1) as f32;
    let dir = Vec3::new(angle.sin() * ELEVATION.cos(), ELEVATION.sin(), angle.cos() * ELEVATION.cos());
    let position = center + dir * distance;
    let view = Mat4::look_at_rh(position, center, Vec3::Y);
    let near = (distance - radius).max(distance * 1e-3);
    let far = distance + radius * 2.0;
    let proj = Mat4::perspective_rh(FOV_Y, aspect, near, far);
    View { view_proj: proj * view, position, projection_y_scale: 1.0 / (FOV_Y * 0.5).tan() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bounds_fit_in_every_frame() {
        let bounds = ([-2.0, -1.0, -0.5], [2.0, 1.0, 0.5]);
        for aspect in [0.5, 1.0, 2.0] {
            for n in 0..8 {
                let v = turntable_view(bounds, n, 8, aspect);
                for corner in 0..8 {
                    let p = Vec3::new(
                        if corner & 1 == 0 { -2.0 } else { 2.0 },
                        if corner & 2 == 0 { -1.0 } else { 1.0 },
                        if corner & 4 == 0 { -0.5 } else { 0.5 },
                    );
                    let c = v.view_proj * p.extend(1.0);
                    let ndc = c.truncate() / c.w;
                    assert!(ndc.x.abs() <= 1.0 && ndc.y.abs() <= 1.0, "aspect {aspect} frame {n}: {ndc}");
                    assert!((0.0..=1.0).contains(&ndc.z), "depth {ndc}");
                }
            }
        }
    }

    #[test]
    fn frame_zero_looks_down_minus_z() {
        let v = turntable_view(([-1.0; 3], [1.0; 3]), 0, 36, 1.0);
        assert!(v.position.z > 0.0 && v.position.x.abs() < 1e-5);
    }
}
