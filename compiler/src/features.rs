//! Feature analysis: which optional parts of the lighting model a material uses. Each
//! feature names a `// #if FEATURE` block of the prelude; a material's shader keeps only
//! the blocks of the features it uses, so what it does not need is never emitted.

use lacquer_schema::{Material, Param};

/// The optional features of the prelude, by the name its `// #if` lines use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize)]
pub struct Features {
    /// Some layer has a sheen lobe (colour not constant black).
    pub sheen: bool,
    /// Some layer's lobe is anisotropic (strength not constant 0).
    pub anisotropy: bool,
    /// Some layer has a thin film of non-zero intensity; the shader then binds the
    /// thin-film LUT of that film's IOR.
    pub thin_film: bool,
    /// The material refracts the opaque scene (`BlendMode::Refraction`): group 3.
    pub refraction: bool,
    /// Some layer passes part of its diffuse light through (factor not constant 0).
    pub diffuse_transmission: bool,
}

impl Features {
    pub fn of(material: &Material) -> Self {
        let sheen = material.layers.iter().any(|l| match &l.medium.sheen.color {
            Param::Constant(c) => c.iter().any(|&v| v > 0.0),
            Param::Texture(b) => b.factor.iter().any(|&v| v > 0.0),
        });
        let anisotropy = material.layers.iter().any(|l| match &l.surface.anisotropy.strength {
            Param::Constant(v) => *v > 0.0,
            Param::Texture(b) => b.factor > 0.0,
        });
        let thin_film = Self::thin_film_ior(material).is_some();
        let diffuse_transmission = material.layers.iter().any(|l| l.medium.diffuse_transmission.factor() > 0.0);
        Features { sheen, anisotropy, thin_film, refraction: false, diffuse_transmission }
    }

    /// The film IOR of the material's thin-film LUT: the first layer with a film of
    /// non-zero intensity (one LUT per material; several films with different IORs in
    /// one stack share the first one's).
    pub fn thin_film_ior(material: &Material) -> Option<f32> {
        material.layers.iter().find_map(|l| {
            let f = l.thin_film.as_ref()?;
            let on = match &f.intensity {
                Param::Constant(v) => *v > 0.0,
                Param::Texture(b) => b.factor > 0.0,
            };
            on.then_some(f.ior)
        })
    }

    fn enabled(&self, name: &str) -> Option<bool> {
        match name {
            "SHEEN" => Some(self.sheen),
            "ANISOTROPY" => Some(self.anisotropy),
            "THIN_FILM" => Some(self.thin_film),
            "REFRACTION" => Some(self.refraction),
            "DIFFUSE_TRANSMISSION" => Some(self.diffuse_transmission),
            _ => None,
        }
    }
}

/// Keeps the lines of `source` whose enclosing `// #if NAME` blocks are all enabled.
/// Blocks nest; an unknown feature name or an unbalanced block is an error.
pub fn specialise(source: &str, features: &Features) -> Result<String, String> {
    let mut out = String::with_capacity(source.len());
    let mut stack: Vec<bool> = Vec::new();
    for (n, line) in source.lines().enumerate() {
        let t = line.trim();
        if let Some(name) = t.strip_prefix("// #if ") {
            let on = features.enabled(name.trim()).ok_or_else(|| format!("line {}: unknown feature `{name}`", n + 1))?;
            stack.push(on);
        } else if t == "// #endif" {
            stack.pop().ok_or_else(|| format!("line {}: #endif without #if", n + 1))?;
        } else if stack.iter().all(|&on| on) {
            out.push_str(line);
            out.push('\n');
        }
    }
    if !stack.is_empty() {
        return Err("unterminated #if block".into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_follow_the_features_and_nest() {
        let src = "a\n// #if SHEEN\nb\n// #if SHEEN\nc\n// #endif\n// #endif\nd\n";
        let sheen = |sheen| Features { sheen, ..Default::default() };
        assert_eq!(specialise(src, &sheen(false)).unwrap(), "a\nd\n");
        assert_eq!(specialise(src, &sheen(true)).unwrap(), "a\nb\nc\nd\n");
    }

    #[test]
    fn unknown_and_unbalanced_blocks_are_errors() {
        assert!(specialise("// #if NOPE\n// #endif\n", &Features::default()).is_err());
        assert!(specialise("// #if SHEEN\n", &Features::default()).is_err());
        assert!(specialise("// #endif\n", &Features::default()).is_err());
    }

    #[test]
    fn the_prelude_specialises_for_every_feature_set() {
        for sheen in [false, true] {
            for anisotropy in [false, true] {
                for thin_film in [false, true] {
                    for refraction in [false, true] {
                        for diffuse_transmission in [false, true] {
                            let f = Features { sheen, anisotropy, thin_film, refraction, diffuse_transmission };
                            specialise(crate::PRELUDE, &f).unwrap();
                        }
                    }
                }
            }
        }
    }
}
