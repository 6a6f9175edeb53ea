//! The turntable camera: an orbit around the scene's bounds. One definition for every
//! renderer of a scene (the real-time path and the reference), so both see the same frame.

use glam::{Mat4, Vec3};

#[derive(Clone, Copy, Debug)]
pub struct View {
    pub view_proj: Mat4,
    /// World to camera (the camera looks down -Z, +Y up): the EXR's `worldToCamera`.
    pub world_to_camera: Mat4,
    pub position: Vec3,
    /// The projection's vertical scale, 1 / tan(fov / 2).
    pub projection_y_scale: f32,
}

/// Vertical field of view of the turntable camera.
const FOV_Y: f32 = 0.6981317; // 40 degrees
/// Elevation above the bounds' centre.
const ELEVATION: f32 = 0.2617994; // 15 degrees

/// The orbit's shape: elevation above the bounds' centre and vertical field of view, in
/// radians (`render --elevation`, `--fov`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orbit {
    pub elevation: f32,
    pub fov_y: f32,
}

impl Default for Orbit {
    fn default() -> Self {
        Orbit { elevation: ELEVATION, fov_y: FOV_Y }
    }
}

/// How every frame is shot: the orbit, or one of the scene's cameras (every frame from
/// it: `render --camera`).
#[derive(Clone, Debug)]
pub enum Shot {
    Orbit(Orbit),
    Camera(crate::Camera),
    /// Orthographic from one side of the bounds (`render --ortho`).
    Ortho(Axis),
}

impl Default for Shot {
    fn default() -> Self {
        Shot::Orbit(Orbit::default())
    }
}

impl Shot {
    /// Frame `n` of `frames`.
    pub fn view(&self, bounds: ([f32; 3], [f32; 3]), n: u32, frames: u32, aspect: f32) -> View {
        match self {
            Shot::Orbit(orbit) => orbit_view(bounds, n, frames, aspect, orbit),
            Shot::Camera(camera) => camera_view(camera, bounds, aspect),
            Shot::Ortho(axis) => ortho_view(*axis, bounds, aspect),
        }
    }
}

/// Frame `n` of `frames` of the default orbit (`orbit_view`).
pub fn turntable_view(bounds: ([f32; 3], [f32; 3]), n: u32, frames: u32, aspect: f32) -> View {
    orbit_view(bounds, n, frames, aspect, &Orbit::default())
}

/// Frame `n` of `frames`: the camera orbits the Y axis through the bounds' centre,
/// starting on +Z at `orbit.elevation`, far enough that the bounding sphere fits the
/// narrower field of view. Depends only on (bounds, n, frames, aspect, orbit), so any
/// subset of frames renders the same pictures as a full run.
pub fn orbit_view(bounds: ([f32; 3], [f32; 3]), n: u32, frames: u32, aspect: f32, orbit: &Orbit) -> View {
    let lo = Vec3::from(bounds.0);
    let hi = Vec3::from(bounds.1);
    let center = (lo + hi) * 0.5;
    let radius = ((hi - lo).length() * 0.5).max(1e-3);
    let fov_y = orbit.fov_y;
    let half_v = fov_y * 0.5;
    let half_fov = half_v.min((half_v.tan() * aspect.max(1e-3)).atan());
    let distance = radius / half_fov.sin() * 1.05;
    let angle = std::f32::consts::TAU * n as f32 / frames.max(1) as f32;
    let e = orbit.elevation;
    let dir = Vec3::new(angle.sin() * e.cos(), e.sin(), angle.cos() * e.cos());
    let position = center + dir * distance;
    // Straight above or below, +Y is the view axis: the frame's up is then -Z (+Z below).
    let up = if e.cos() < 1e-4 { Vec3::new(-angle.sin(), 0.0, -angle.cos()) * e.sin().signum() } else { Vec3::Y };
    let view = Mat4::look_at_rh(position, center, up);
    let near = (distance - radius).max(distance * 1e-3);
    let far = distance + radius * 2.0;
    let proj = Mat4::perspective_rh(fov_y, aspect, near, far);
    View { view_proj: proj * view, world_to_camera: view, position, projection_y_scale: 1.0 / half_v.tan() }
}

/// A scene camera's view: its transform inverted (it looks down -Z, +Y up), its yfov and
/// znear, its zfar or, without one (infinite), far enough for the whole bounds.
pub fn camera_view(camera: &crate::Camera, bounds: ([f32; 3], [f32; 3]), aspect: f32) -> View {
    let transform = Mat4::from_cols_array_2d(&camera.transform);
    let position = transform.transform_point3(Vec3::ZERO);
    let (lo, hi) = (Vec3::from(bounds.0), Vec3::from(bounds.1));
    let reach = position.distance((lo + hi) * 0.5) + (hi - lo).length();
    let near = camera.znear.max(1e-6);
    let far = camera.zfar.filter(|f| *f > near).unwrap_or((reach * 1.01).max(near * 2.0));
    let proj = Mat4::perspective_rh(camera.yfov, aspect, near, far);
    let world_to_camera = transform.inverse();
    View { view_proj: proj * world_to_camera, world_to_camera, position, projection_y_scale: 1.0 / (camera.yfov * 0.5).tan() }
}

impl View {
    /// An orthographic view: its projection keeps w = 1 (parallel rays, no eye point).
    pub fn is_orthographic(&self) -> bool {
        self.view_proj.row(3).abs_diff_eq(glam::Vec4::W, 1e-6)
    }
}

/// A side of the bounds an orthographic view looks from (`--ortho +X`): the camera stands
/// on that side and looks back through the centre.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    PosX,
    NegX,
    PosY,
    NegY,
    PosZ,
    NegZ,
}

impl Axis {
    pub const ALL: [Axis; 6] = [Axis::PosX, Axis::NegX, Axis::PosY, Axis::NegY, Axis::PosZ, Axis::NegZ];

    /// `+X`, `-Y`, ...
    pub fn name(self) -> &'static str {
        ["+X", "-X", "+Y", "-Y", "+Z", "-Z"][self as usize]
    }

    /// The name UsdGeomModelAPI gives its card texture (`model:cardTextureXPos`): XPos, ...
    pub fn card_name(self) -> &'static str {
        ["XPos", "XNeg", "YPos", "YNeg", "ZPos", "ZNeg"][self as usize]
    }

    /// The direction from the bounds' centre to the camera, and the frame's up: +Z for
    /// the X and Y sides, +Y from +Z and -Y from -Z, as the card of each side is drawn
    /// (the usd-wg Teapot's `model:cardTexture*`: from +X, +Y runs right and +Z up; from
    /// -Z the picture is upside down, +X to the right as from +Z).
    pub fn direction_and_up(self) -> (Vec3, Vec3) {
        match self {
            Axis::PosX => (Vec3::X, Vec3::Z),
            Axis::NegX => (Vec3::NEG_X, Vec3::Z),
            Axis::PosY => (Vec3::Y, Vec3::Z),
            Axis::NegY => (Vec3::NEG_Y, Vec3::Z),
            Axis::PosZ => (Vec3::Z, Vec3::Y),
            Axis::NegZ => (Vec3::NEG_Z, Vec3::NEG_Y),
        }
    }

    /// The bounds' face seen from this side: (width, height) in the frame.
    pub fn face(self, bounds: ([f32; 3], [f32; 3])) -> (f32, f32) {
        let size = Vec3::from(bounds.1) - Vec3::from(bounds.0);
        let (dir, up) = self.direction_and_up();
        let right = (-dir).cross(up);
        (right.abs().dot(size), up.abs().dot(size))
    }
}

impl std::str::FromStr for Axis {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Axis::ALL
            .into_iter()
            .find(|a| a.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| format!("axis {s:?} is not one of +X -X +Y -Y +Z -Z"))
    }
}

/// How far back (in bounding radii) an orthographic view's eye stands: the shading's
/// view vector, taken from the eye, is then the axis within a thousandth of a radian.
const ORTHO_EYE_RADII: f32 = 1000.0;

/// An orthographic view from `axis`, framed like USD's card draw mode: the bounds' face
/// on that side fills the frame (centred, its longer side to the frame's edges when the
/// frame's proportions differ from the face's), the depth range the bounds' thickness.
pub fn ortho_view(axis: Axis, bounds: ([f32; 3], [f32; 3]), aspect: f32) -> View {
    let (lo, hi) = (Vec3::from(bounds.0), Vec3::from(bounds.1));
    let center = (lo + hi) * 0.5;
    let radius = ((hi - lo).length() * 0.5).max(1e-3);
    let (dir, up) = axis.direction_and_up();
    let (w, h) = axis.face(bounds);
    let (w, h) = (w.max(1e-6), h.max(1e-6));
    // Fit the face: the half-height that keeps both its sides inside the frame.
    let half_h = (h * 0.5).max(w * 0.5 / aspect.max(1e-6));
    let half_w = half_h * aspect.max(1e-6);
    let depth = dir.abs().dot(hi - lo) * 0.5;
    let distance = radius * ORTHO_EYE_RADII;
    let position = center + dir * distance;
    let view = Mat4::look_at_rh(position, center, up);
    // A margin of a thousandth of the radius keeps faces on the bounds inside the depth range.
    let margin = radius * 1e-3;
    let proj = Mat4::orthographic_rh(-half_w, half_w, -half_h, half_h, distance - depth - margin, distance + depth + margin);
    // Pixels per world unit at the eye's distance, as a perspective of this scale would give.
    View { view_proj: proj * view, world_to_camera: view, position, projection_y_scale: distance / half_h }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ndc(v: &View, p: Vec3) -> Vec3 {
        let c = v.view_proj * p.extend(1.0);
        c.truncate() / c.w
    }

    #[test]
    fn the_orbit_takes_its_elevation_and_field_of_view() {
        let bounds = ([-1.0; 3], [1.0; 3]);
        for deg in [-90.0f32, -30.0, 0.0, 45.0, 90.0] {
            let orbit = Orbit { elevation: deg.to_radians(), fov_y: 0.5 };
            let v = orbit_view(bounds, 3, 8, 1.0, &orbit);
            let dir = v.position.normalize();
            assert!((dir.y - deg.to_radians().sin()).abs() < 1e-5, "{deg}: {dir}");
            assert!(v.view_proj.is_finite(), "{deg}");
            assert!(ndc(&v, Vec3::ZERO).truncate().length() < 1e-5, "the centre is in the middle");
        }
        // A narrower field of view stands further away to fit the same bounds.
        let wide = orbit_view(bounds, 0, 8, 1.0, &Orbit { fov_y: 1.0, ..Orbit::default() });
        let narrow = orbit_view(bounds, 0, 8, 1.0, &Orbit { fov_y: 0.3, ..Orbit::default() });
        assert!(narrow.position.length() > 2.5 * wide.position.length());
        assert_eq!(narrow.projection_y_scale, 1.0 / 0.15f32.tan());
    }

    #[test]
    fn a_scene_camera_is_its_transform_and_projection() {
        // At (0, 0, 5) looking down -Z with yfov 60 degrees: a point on its axis maps to the
        // centre, one at tan(30) x distance above it to the top edge.
        let mut transform = Mat4::IDENTITY;
        transform.w_axis = Vec3::new(0.0, 0.0, 5.0).extend(1.0);
        let camera = crate::Camera {
            name: "cam".into(),
            transform: transform.to_cols_array_2d(),
            yfov: 60f32.to_radians(),
            znear: 0.1,
            zfar: None,
        };
        let v = Shot::Camera(camera).view(([-1.0; 3], [1.0; 3]), 7, 36, 2.0);
        assert_eq!(v.position, Vec3::new(0.0, 0.0, 5.0));
        assert!(ndc(&v, Vec3::ZERO).truncate().length() < 1e-5);
        let top = ndc(&v, Vec3::new(0.0, 5.0 * 30f32.to_radians().tan(), 0.0));
        assert!((top.y - 1.0).abs() < 1e-4, "{top}");
        let far = ndc(&v, Vec3::new(0.0, 0.0, -1.0));
        assert!((0.0..1.0).contains(&far.z), "the far side of the bounds is inside the depth range: {far}");
    }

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
    fn an_orthographic_view_frames_the_bounds_face_like_usd_cards() {
        let bounds = ([-1.0, 0.0, -3.0], [1.0, 0.5, 1.0]);
        // Each side: where the corners of the bounds land (x right, y up), as the usd-wg
        // Teapot's cards show them: from +X, +Y runs right and +Z up.
        let cases = [
            (Axis::PosX, Vec3::Y, Vec3::Z),
            (Axis::NegX, Vec3::NEG_Y, Vec3::Z),
            (Axis::PosY, Vec3::NEG_X, Vec3::Z),
            (Axis::NegY, Vec3::X, Vec3::Z),
            (Axis::PosZ, Vec3::X, Vec3::Y),
            (Axis::NegZ, Vec3::X, Vec3::NEG_Y),
        ];
        for (axis, right, up) in cases {
            let (w, h) = axis.face(bounds);
            let v = ortho_view(axis, bounds, w / h);
            assert!(v.is_orthographic(), "{axis:?}");
            let center = Vec3::new(0.0, 0.25, -1.0);
            let size = Vec3::new(2.0, 0.5, 4.0);
            // The face's right and top edges reach the frame's.
            let r = ndc(&v, center + right * size * 0.5);
            let t = ndc(&v, center + up * size * 0.5);
            assert!((r.x - 1.0).abs() < 1e-4 && r.y.abs() < 1e-4, "{axis:?} right {r}");
            assert!((t.y - 1.0).abs() < 1e-4 && t.x.abs() < 1e-4, "{axis:?} top {t}");
            // Every corner inside the frame and the depth range; nearer the camera, nearer 0.
            for corner in 0..8 {
                let p = Vec3::new(
                    if corner & 1 == 0 { -1.0 } else { 1.0 },
                    if corner & 2 == 0 { 0.0 } else { 0.5 },
                    if corner & 4 == 0 { -3.0 } else { 1.0 },
                );
                let c = ndc(&v, p);
                assert!(c.x.abs() <= 1.0 + 1e-4 && c.y.abs() <= 1.0 + 1e-4 && (0.0..=1.0).contains(&c.z), "{axis:?} {c}");
            }
            let (dir, _) = axis.direction_and_up();
            assert!(ndc(&v, center + dir).z < ndc(&v, center - dir).z, "{axis:?}");
            assert!((v.position - center).normalize().abs_diff_eq(dir, 1e-5));
        }
        // A wider frame than the face: the face's height fills it, centred.
        let (w, h) = Axis::PosZ.face(bounds);
        assert_eq!((w, h), (2.0, 0.5));
        let v = ortho_view(Axis::PosZ, bounds, 8.0);
        let r = ndc(&v, Vec3::new(1.0, 0.25, 0.0));
        assert!((r.x - 0.5).abs() < 1e-4, "{r}");
        assert!(!orbit_view(bounds, 0, 1, 1.0, &Orbit::default()).is_orthographic());
        assert_eq!("-y".parse::<Axis>(), Ok(Axis::NegY));
        assert!("X".parse::<Axis>().is_err());
    }

    #[test]
    fn frame_zero_looks_down_minus_z() {
        let v = turntable_view(([-1.0; 3], [1.0; 3]), 0, 36, 1.0);
        assert!(v.position.z > 0.0 && v.position.x.abs() < 1e-5);
    }
}
