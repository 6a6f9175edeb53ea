//! Arbitrary output variables (AOVs): what a compositor reads besides the beauty. Their
//! pass runs, and their planes are read back and written, only when they are asked for.

/// The AOVs a render writes next to the beauty, as channels of the same EXR.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Aovs {
    /// `N.X`, `N.Y`, `N.Z`: the world-space shading normal of the nearest surface (its
    /// top layer's normal map applied, flipped on the back faces of double-sided
    /// materials); 0 where nothing is hit.
    pub normal: bool,
    /// `Z`: distance from the camera along its view axis, in scene units; infinity where
    /// nothing is hit.
    pub depth: bool,
}

impl Aovs {
    pub fn any(self) -> bool {
        self.normal || self.depth
    }
}

/// The AOV planes of one frame, rows top to bottom (None: not asked for).
#[derive(Clone, Debug, Default)]
pub struct AovPlanes {
    /// RGBA per texel: the normal, and 1 where a surface is hit.
    pub normal: Option<Vec<half::f16>>,
    pub depth: Option<Vec<f32>>,
}

pub(crate) const NORMAL_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
pub(crate) const Z_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
