//! The model's parameter ranges and defaults, once: one table per part of the model
//! (layer, thin film, material), naming each parameter by its path in the model (as the
//! native format spells it: `surface/roughness`), and one sanitize step that every
//! importer runs on every material it maps. Importers map values as read; this step
//! replaces what is not a finite number by the default ("parameter-bad-value") and clamps
//! what is out of range ("parameter-out-of-range"), each with a warning naming the
//! material and the parameter where the asset has it (see [`Origins`]). The `Default`
//! impls of the model take their values from here.

use std::collections::BTreeMap;

use crate::{Diagnostic, Layer, Material, Param, Severity, TextureBinding, ThinFilm};

/// A closed range (`hi` may be infinite).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub lo: f32,
    pub hi: f32,
}

impl Range {
    pub const UNIT: Range = Range { lo: 0.0, hi: 1.0 };
    pub const NON_NEGATIVE: Range = Range { lo: 0.0, hi: f32::INFINITY };
    pub const ANY: Range = Range { lo: f32::NEG_INFINITY, hi: f32::INFINITY };
    /// An IOR of a format without KHR_materials_ior's special 0.
    pub const IOR: Range = Range { lo: 1.0, hi: f32::INFINITY };

    pub fn contains(self, x: f32) -> bool {
        x >= self.lo && x <= self.hi
    }

    /// "[0, 1]", ">= 0", "any".
    pub fn text(self) -> String {
        match (self.lo.is_finite(), self.hi.is_finite()) {
            (true, true) => format!("[{}, {}]", self.lo, self.hi),
            (true, false) => format!(">= {}", self.lo),
            (false, true) => format!("<= {}", self.hi),
            (false, false) => "any".into(),
        }
    }
}

/// A scalar's range and default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scalar {
    pub range: Range,
    pub default: f32,
}

/// A colour's range (per component) and default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Color {
    pub range: Range,
    pub default: [f32; 3],
}

const fn unit(default: f32) -> Scalar {
    Scalar { range: Range::UNIT, default }
}
const fn non_negative(default: f32) -> Scalar {
    Scalar { range: Range::NON_NEGATIVE, default }
}
const fn any(default: f32) -> Scalar {
    Scalar { range: Range::ANY, default }
}
const fn unit_color(default: [f32; 3]) -> Color {
    Color { range: Range::UNIT, default }
}

// Every parameter's range and default. Texture bindings hold the parameter's range in
// their factor; a bare binding's (normal map, direction, occlusion) is its factor's.
pub const NORMAL_SCALE: Scalar = any(1.0);
pub const ROUGHNESS: Scalar = unit(1.0);
pub const ANISOTROPY_STRENGTH: Scalar = unit(0.0);
/// Radians: any angle.
pub const ANISOTROPY_ROTATION: Scalar = any(0.0);
pub const ANISOTROPY_DIRECTION: Scalar = any(1.0);
pub const DENSITY: Scalar = unit(1.0);
/// Scene units.
pub const THICKNESS: Scalar = non_negative(0.0);
pub const ALBEDO: Color = unit_color([1.0; 3]);
pub const METALNESS: Scalar = unit(0.0);
/// >= 1, or 0: KHR_materials_ior's special value, F0 = 1 (`Rule::Ior`).
pub const IOR: f32 = 1.5;
/// F0 is capped at 1 in shading, so a colour over 1 is meaningful (KHR_materials_specular).
pub const SPECULAR_COLOR: Color = Color { range: Range::NON_NEGATIVE, default: [1.0; 3] };
pub const SPECULAR_STRENGTH: Scalar = unit(1.0);
pub const SHEEN_COLOR: Color = unit_color([0.0; 3]);
pub const SHEEN_ROUGHNESS: Scalar = unit(0.0);
pub const TRANSMITTANCE: Scalar = unit(0.0);
pub const ABSORPTION_COLOR: Color = unit_color([1.0; 3]);
pub const SCATTERING: Scalar = non_negative(0.0);
pub const DISPERSION: Scalar = non_negative(0.0);
pub const DIFFUSE_TRANSMISSION: Scalar = unit(0.0);
pub const DIFFUSE_TRANSMISSION_COLOR: Color = unit_color([1.0; 3]);
pub const THIN_FILM_INTENSITY: Scalar = unit(0.0);
pub const THIN_FILM_IOR: Scalar = Scalar { range: Range::IOR, default: 1.3 };
/// Nanometres.
pub const THIN_FILM_THICKNESS_MIN: Scalar = non_negative(100.0);
pub const THIN_FILM_THICKNESS_MAX: Scalar = non_negative(400.0);
pub const THIN_FILM_THICKNESS: Scalar = any(1.0);
/// Emitted radiance: any strength.
pub const EMISSION: Color = Color { range: Range::NON_NEGATIVE, default: [0.0; 3] };
pub const OCCLUSION_STRENGTH: Scalar = unit(1.0);
/// A cutoff over 1 discards every fragment (glTF allows any cutoff >= 0).
pub const ALPHA_CUTOFF: Scalar = non_negative(0.5);

/// Where a parameter's value lies in a part of the model, and how it is checked.
pub enum Field<T> {
    /// A constant or a texture binding (its factor).
    Scalar(Scalar, fn(&mut T) -> &mut Param<f32>),
    Color(Color, fn(&mut T) -> &mut Param<[f32; 3]>),
    /// A plain number (None: not there, as a cutoff without MASK).
    Number(Scalar, fn(&mut T) -> Option<&mut f32>),
    Rgb(Color, fn(&mut T) -> &mut [f32; 3]),
    /// A bare texture binding: its factor.
    Binding(Scalar, fn(&mut T) -> Option<&mut TextureBinding<f32>>),
    /// An IOR: >= 1, or exactly 0 (F0 = 1).
    Ior(f32, fn(&mut T) -> &mut f32),
    /// A distance: finite and > 0, or none (infinite); anything else becomes none.
    Distance(fn(&mut T) -> &mut Option<f32>),
}

/// One parameter: its path in the model under its part, and its field.
pub struct Parameter<T: 'static> {
    pub path: &'static str,
    pub field: Field<T>,
}

const fn p<T>(path: &'static str, field: Field<T>) -> Parameter<T> {
    Parameter { path, field }
}

/// Every parameter of a layer (its thin film's are in [`THIN_FILM_PARAMETERS`]).
pub const LAYER_PARAMETERS: &[Parameter<Layer>] = &[
    p("surface/normal", Field::Binding(NORMAL_SCALE, |l| l.surface.normal.as_mut())),
    p("surface/roughness", Field::Scalar(ROUGHNESS, |l| &mut l.surface.roughness)),
    p("surface/anisotropy/strength", Field::Scalar(ANISOTROPY_STRENGTH, |l| &mut l.surface.anisotropy.strength)),
    p("surface/anisotropy/rotation", Field::Number(ANISOTROPY_ROTATION, |l| Some(&mut l.surface.anisotropy.rotation))),
    p("surface/anisotropy/direction", Field::Binding(ANISOTROPY_DIRECTION, |l| l.surface.anisotropy.direction.as_mut())),
    p("macro/density", Field::Scalar(DENSITY, |l| &mut l.macro_.density)),
    p("macro/thickness", Field::Scalar(THICKNESS, |l| &mut l.macro_.thickness)),
    p("medium/albedo", Field::Color(ALBEDO, |l| &mut l.medium.albedo)),
    p("medium/metalness", Field::Scalar(METALNESS, |l| &mut l.medium.metalness)),
    p("medium/specular/ior", Field::Ior(IOR, |l| &mut l.medium.specular.ior)),
    p("medium/specular/color", Field::Color(SPECULAR_COLOR, |l| &mut l.medium.specular.color)),
    p("medium/specular/strength", Field::Scalar(SPECULAR_STRENGTH, |l| &mut l.medium.specular.strength)),
    p("medium/sheen/color", Field::Color(SHEEN_COLOR, |l| &mut l.medium.sheen.color)),
    p("medium/sheen/roughness", Field::Scalar(SHEEN_ROUGHNESS, |l| &mut l.medium.sheen.roughness)),
    p("medium/transmittance", Field::Scalar(TRANSMITTANCE, |l| &mut l.medium.transmittance)),
    p("medium/absorption/color", Field::Rgb(ABSORPTION_COLOR, |l| &mut l.medium.absorption.color)),
    p("medium/absorption/distance", Field::Distance(|l| &mut l.medium.absorption.distance)),
    p("medium/scattering", Field::Scalar(SCATTERING, |l| &mut l.medium.scattering)),
    p("medium/dispersion", Field::Number(DISPERSION, |l| Some(&mut l.medium.dispersion))),
    p("medium/diffuse_transmission", Field::Scalar(DIFFUSE_TRANSMISSION, |l| &mut l.medium.diffuse_transmission)),
    p(
        "medium/diffuse_transmission_color",
        Field::Color(DIFFUSE_TRANSMISSION_COLOR, |l| &mut l.medium.diffuse_transmission_color),
    ),
];

/// Every parameter of a layer's thin film, under `thin_film/`.
pub const THIN_FILM_PARAMETERS: &[Parameter<ThinFilm>] = &[
    p("intensity", Field::Scalar(THIN_FILM_INTENSITY, |f| &mut f.intensity)),
    p("ior", Field::Number(THIN_FILM_IOR, |f| Some(&mut f.ior))),
    p("thickness_min", Field::Number(THIN_FILM_THICKNESS_MIN, |f| Some(&mut f.thickness_min))),
    p("thickness_max", Field::Number(THIN_FILM_THICKNESS_MAX, |f| Some(&mut f.thickness_max))),
    p("thickness", Field::Binding(THIN_FILM_THICKNESS, |f| f.thickness.as_mut())),
];

/// The material's own parameters.
pub const MATERIAL_PARAMETERS: &[Parameter<Material>] = &[
    p("emission", Field::Color(EMISSION, |m| &mut m.emission)),
    p("occlusion", Field::Binding(OCCLUSION_STRENGTH, |m| m.occlusion.as_mut())),
    p(
        "alpha/cutoff",
        Field::Number(ALPHA_CUTOFF, |m| match &mut m.alpha {
            crate::AlphaMode::Mask { cutoff } => Some(cutoff),
            _ => None,
        }),
    ),
];

/// The place and name a parameter has in the asset.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Origin {
    /// A JSON pointer, a prim path with its input.
    pub location: String,
    /// The name the format gives it (`clearcoatFactor`, `inputs:metallic`).
    pub name: String,
}

/// Where an importer read a material's parameters, so that the sanitize step's warnings
/// point into the asset rather than into the model.
#[derive(Clone, Debug, Default)]
pub struct Origins {
    /// Names the material in messages: `material 3 ("Glass")`.
    pub label: String,
    /// The material's own place: where a parameter of no known origin is reported.
    pub location: String,
    /// By model path (`layers/1/medium/metalness`, `emission`; a texture's factor is at
    /// its parameter's path unless given at `.../factor`).
    pub fields: BTreeMap<String, Origin>,
    /// Parts the asset writes in the model's own shape, as (model path prefix, the
    /// asset's pointer to it): a parameter under the prefix is at the pointer plus the
    /// rest of its path, named by its model path (native documents, the vendor extension).
    pub written: Vec<(String, String)>,
}

impl Origins {
    pub fn new(label: impl Into<String>, location: impl Into<String>) -> Self {
        Origins { label: label.into(), location: location.into(), ..Default::default() }
    }

    /// Records that the parameter at model path `path` was read at `location` as `name`.
    pub fn set(&mut self, path: impl Into<String>, location: impl Into<String>, name: impl Into<String>) {
        self.fields.insert(path.into(), Origin { location: location.into(), name: name.into() });
    }

    /// Records a part written in the model's own shape (see `written`).
    pub fn written(&mut self, prefix: impl Into<String>, pointer: impl Into<String>) {
        self.written.push((prefix.into(), pointer.into()));
    }

    /// Where and under what name the asset has the value at `path`; `layers` names the
    /// layers in model-shaped parts.
    fn of(&self, path: &str, layers: &[String]) -> Origin {
        if let Some(o) = self.fields.get(path).or_else(|| path.strip_suffix("/factor").and_then(|p| self.fields.get(p))) {
            return o.clone();
        }
        for (prefix, pointer) in &self.written {
            let rest = if prefix.is_empty() {
                Some(path)
            } else {
                path.strip_prefix(prefix.as_str()).and_then(|r| r.strip_prefix('/'))
            };
            if let Some(rest) = rest {
                return Origin { location: format!("{pointer}/{rest}"), name: model_name(path, layers) };
            }
        }
        Origin { location: self.location.clone(), name: model_name(path, layers) }
    }
}

/// `layer 1 ("base") surface.roughness.factor`, `emission`: a model path for people.
fn model_name(path: &str, layers: &[String]) -> String {
    let mut parts = path.split('/');
    if path.starts_with("layers/") {
        parts.next();
        let l: usize = parts.next().and_then(|i| i.parse().ok()).unwrap_or(0);
        let rest: Vec<&str> = parts.collect();
        let name = layers.get(l).map_or(String::new(), |n| format!(" ({n:?})"));
        return format!("layer {l}{name} {}", rest.join("."));
    }
    parts.collect::<Vec<_>>().join(".")
}

/// One material's checks, collecting their diagnostics.
struct Sanitizer<'a> {
    origins: &'a Origins,
    layers: Vec<String>,
    diagnostics: Vec<Diagnostic>,
}

impl Sanitizer<'_> {
    fn warn(&mut self, code: &str, path: &str, message: impl FnOnce(&str, &str) -> String) {
        let o = self.origins.of(path, &self.layers);
        let message = message(&self.origins.label, &o.name);
        self.diagnostics.push(warning(code, &o.location, message));
    }

    fn number(&mut self, x: &mut f32, s: Scalar, path: &str) {
        if let Some((code, tail)) = fix_number(x, s) {
            self.warn(code, path, |label, name| format!("{label}: {name}{tail}"));
        }
    }

    fn rgb(&mut self, c: &mut [f32; 3], s: Color, path: &str) {
        if let Some((code, tail)) = fix_rgb(c, s) {
            self.warn(code, path, |label, name| format!("{label}: {name}{tail}"));
        }
    }

    fn uv(&mut self, b: &mut TextureBinding<impl Copy>, path: &str) {
        let Some(t) = &mut b.uv_transform else { return };
        let d = crate::UvTransform::default();
        let fix = |key: &str, v: &mut [f32], default: &[f32], this: &mut Self| {
            if v.iter().any(|x| !x.is_finite()) {
                let shown = format!("{v:?}");
                v.copy_from_slice(default);
                let p = format!("{path}/uv_transform/{key}");
                this.warn("parameter-bad-value", &p, |label, name| {
                    format!("{label}: {name} is {shown}, not finite; the default {default:?} is used")
                });
            }
        };
        fix("offset", &mut t.offset, &d.offset, self);
        fix("rotation", std::slice::from_mut(&mut t.rotation), &[d.rotation], self);
        fix("scale", &mut t.scale, &d.scale, self);
    }

    fn field<T>(&mut self, x: &mut T, f: &Field<T>, path: &str) {
        match f {
            Field::Scalar(s, get) => match get(x) {
                Param::Constant(v) => self.number(v, *s, path),
                Param::Texture(b) => {
                    self.number(&mut b.factor, *s, &format!("{path}/factor"));
                    self.uv(b, path);
                }
            },
            Field::Color(s, get) => match get(x) {
                Param::Constant(c) => self.rgb(c, *s, path),
                Param::Texture(b) => {
                    self.rgb(&mut b.factor, *s, &format!("{path}/factor"));
                    self.uv(b, path);
                }
            },
            Field::Number(s, get) => {
                if let Some(v) = get(x) {
                    self.number(v, *s, path);
                }
            }
            Field::Rgb(s, get) => self.rgb(get(x), *s, path),
            Field::Binding(s, get) => {
                if let Some(b) = get(x) {
                    self.number(&mut b.factor, *s, &format!("{path}/factor"));
                    self.uv(b, path);
                }
            }
            Field::Ior(default, get) => {
                let ior = get(x);
                if *ior == 0.0 {
                    return; // KHR_materials_ior's F0 = 1
                }
                self.number(ior, Scalar { range: Range::IOR, default: *default }, path);
            }
            Field::Distance(get) => {
                let d = get(x);
                if let Some(v) = *d {
                    if !v.is_finite() || v <= 0.0 {
                        *d = None;
                        self.warn("parameter-out-of-range", path, |label, name| {
                            format!("{label}: {name} is {v}, but it must be finite and > 0; the default (none: no absorption) is used")
                        });
                    }
                }
            }
        }
    }
}

/// `x` made finite (else the default: "parameter-bad-value") and clamped into the range
/// ("parameter-out-of-range"): the code and what to say after the parameter's name.
fn fix_number(x: &mut f32, s: Scalar) -> Option<(&'static str, String)> {
    let v = *x;
    if !v.is_finite() {
        *x = s.default;
        Some(("parameter-bad-value", format!(" is {v}, not a finite number; the default {} is used", s.default)))
    } else if !s.range.contains(v) {
        *x = v.clamp(s.range.lo, s.range.hi);
        Some(("parameter-out-of-range", format!(" is {v}, outside its range {}; clamped to {}", s.range.text(), *x)))
    } else {
        None
    }
}

/// As `fix_number` for a colour, per component.
fn fix_rgb(c: &mut [f32; 3], s: Color) -> Option<(&'static str, String)> {
    let v = *c;
    if v.iter().any(|x| !x.is_finite()) {
        *c = s.default;
        Some(("parameter-bad-value", format!(" is {v:?}, not three finite numbers; the default {:?} is used", s.default)))
    } else if !v.iter().all(|&x| s.range.contains(x)) {
        *c = v.map(|x| x.clamp(s.range.lo, s.range.hi));
        Some((
            "parameter-out-of-range",
            format!(" is {v:?}, outside its range {} per component; clamped to {c:?}", s.range.text()),
        ))
    } else {
        None
    }
}

fn warning(code: &str, location: &str, message: String) -> Diagnostic {
    Diagnostic { severity: Severity::Warning, code: code.into(), location: location.into(), message }
}

/// The sanitize step's check of one number, for an importer's own rules (a format's
/// range that the model does not have, or a value that becomes part of a product): `x`
/// made finite and clamped into `s`, and the warning saying so, as the sanitize step's.
pub fn check_number(x: &mut f32, s: Scalar, label: &str, name: &str, location: &str) -> Option<Diagnostic> {
    fix_number(x, s).map(|(code, tail)| warning(code, location, format!("{label}: {name}{tail}")))
}

/// As [`check_number`] for a colour, per component.
pub fn check_rgb(c: &mut [f32; 3], s: Color, label: &str, name: &str, location: &str) -> Option<Diagnostic> {
    fix_rgb(c, s).map(|(code, tail)| warning(code, location, format!("{label}: {name}{tail}")))
}

/// Every parameter of `material` made finite and brought into its range, as the tables
/// say; one warning per value changed, located by `origins`.
pub fn sanitize_material(material: &mut Material, origins: &Origins) -> Vec<Diagnostic> {
    let mut s =
        Sanitizer { origins, layers: material.layers.iter().map(|l| l.name.clone()).collect(), diagnostics: Vec::new() };
    for (l, layer) in material.layers.iter_mut().enumerate() {
        for p in LAYER_PARAMETERS {
            s.field(layer, &p.field, &format!("layers/{l}/{}", p.path));
        }
        if let Some(film) = &mut layer.thin_film {
            for p in THIN_FILM_PARAMETERS {
                s.field(film, &p.field, &format!("layers/{l}/thin_film/{}", p.path));
            }
        }
    }
    for p in MATERIAL_PARAMETERS {
        s.field(material, &p.field, p.path);
    }
    s.diagnostics
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AlphaMode, Channels, UvTransform};

    fn binding<T>(factor: T) -> TextureBinding<T> {
        TextureBinding { texture: 0, channels: Channels::R, factor, uv_set: 0, uv_transform: None }
    }

    /// A material with every optional part present (normal map, direction, film and its
    /// thickness texture, occlusion, a cutoff), every value in range.
    fn full() -> Material {
        let mut m = Material { name: "full".into(), alpha: AlphaMode::Mask { cutoff: 0.5 }, ..Default::default() };
        m.occlusion = Some(binding(1.0));
        let l = &mut m.layers[0];
        l.surface.normal = Some(binding(1.0));
        l.surface.anisotropy.direction = Some(binding(1.0));
        l.thin_film = Some(ThinFilm { thickness: Some(binding(1.0)), ..Default::default() });
        m
    }

    fn origins() -> Origins {
        let mut o = Origins::new("material 0 (\"full\")", "/materials/0");
        o.written("", "/materials/0");
        o
    }

    /// Values outside `s`: (value, what it becomes, code).
    fn outside(s: Scalar) -> Vec<(f32, f32, &'static str)> {
        let mut v = vec![(f32::NAN, s.default, "parameter-bad-value"), (f32::INFINITY, s.default, "parameter-bad-value")];
        if s.range.lo.is_finite() {
            v.push((s.range.lo - 0.5, s.range.lo, "parameter-out-of-range"));
        }
        if s.range.hi.is_finite() {
            v.push((s.range.hi + 0.5, s.range.hi, "parameter-out-of-range"));
        }
        v
    }

    /// Runs one case: `set` puts `value` at `path` of a full material; `get` reads back.
    fn case(path: &str, set: impl Fn(&mut Material), read: impl Fn(&mut Material) -> f32, want: f32, code: &str) {
        let mut m = full();
        set(&mut m);
        let d = sanitize_material(&mut m, &origins());
        assert_eq!(d.len(), 1, "{path}: {d:?}");
        assert_eq!(
            (d[0].code.as_str(), d[0].location.as_str()),
            (code, format!("/materials/0/{path}").as_str()),
            "{path}: {d:?}"
        );
        assert!(d[0].message.starts_with("material 0 (\"full\"): "), "{d:?}");
        let got = read(&mut m);
        assert!(got == want, "{path}: {got} instead of {want}");
        assert!(sanitize_material(&mut m, &origins()).is_empty(), "{path}: sanitized twice");
    }

    /// Every parameter of every table, as a constant and as a texture's factor: NaN and
    /// infinity become the default, values under or over the range are clamped, each with
    /// one warning at the parameter's place.
    #[test]
    fn every_parameter_of_the_tables_is_made_finite_and_clamped() {
        fn cases<T: 'static>(
            params: &'static [Parameter<T>],
            prefix: &str,
            part: fn(&mut Material) -> &mut T,
            count: &mut usize,
        ) {
            for p in params {
                let path = format!("{prefix}{}", p.path);
                match &p.field {
                    Field::Scalar(s, get) => {
                        for (v, want, code) in outside(*s) {
                            case(&path, |m| *get(part(m)) = Param::Constant(v), |m| get(part(m)).factor(), want, code);
                            let factor = format!("{path}/factor");
                            case(
                                &factor,
                                |m| *get(part(m)) = Param::Texture(binding(v)),
                                |m| get(part(m)).factor(),
                                want,
                                code,
                            );
                        }
                    }
                    Field::Color(s, get) => {
                        for (v, want, code) in outside(Scalar { range: s.range, default: s.default[0] }) {
                            let c = [v, s.default[1], s.default[2]];
                            case(&path, |m| *get(part(m)) = Param::Constant(c), |m| get(part(m)).factor()[0], want, code);
                        }
                    }
                    Field::Number(s, get) => {
                        for (v, want, code) in outside(*s) {
                            case(&path, |m| *get(part(m)).unwrap() = v, |m| *get(part(m)).unwrap(), want, code);
                        }
                    }
                    Field::Rgb(s, get) => {
                        for (v, want, code) in outside(Scalar { range: s.range, default: s.default[0] }) {
                            case(&path, |m| get(part(m))[0] = v, |m| get(part(m))[0], want, code);
                        }
                    }
                    Field::Binding(s, get) => {
                        for (v, want, code) in outside(*s) {
                            let factor = format!("{path}/factor");
                            case(&factor, |m| get(part(m)).unwrap().factor = v, |m| get(part(m)).unwrap().factor, want, code);
                        }
                    }
                    Field::Ior(default, get) => {
                        for (v, want, code) in outside(Scalar { range: Range::IOR, default: *default }) {
                            case(&path, |m| *get(part(m)) = v, |m| *get(part(m)), want, code);
                        }
                    }
                    Field::Distance(get) => {
                        for v in [0.0, -2.0, f32::NAN, f32::INFINITY] {
                            let (code, none) = ("parameter-out-of-range", -1.0);
                            case(&path, |m| *get(part(m)) = Some(v), |m| get(part(m)).unwrap_or(none), none, code);
                        }
                    }
                }
                *count += 1;
            }
        }
        let mut count = 0;
        cases(LAYER_PARAMETERS, "layers/0/", |m| &mut m.layers[0], &mut count);
        cases(THIN_FILM_PARAMETERS, "layers/0/thin_film/", |m| m.layers[0].thin_film.as_mut().unwrap(), &mut count);
        cases(MATERIAL_PARAMETERS, "", |m| m, &mut count);
        assert_eq!(count, LAYER_PARAMETERS.len() + THIN_FILM_PARAMETERS.len() + MATERIAL_PARAMETERS.len());
        assert_eq!(count, 29, "every parameter of the model has a row");
    }

    #[test]
    fn values_in_range_and_the_special_ior_pass_untouched() {
        let mut m = full();
        m.layers[0].medium.specular.ior = 0.0;
        m.layers[0].medium.specular.color = Param::Constant([3.0, 0.5, 1.0]);
        m.layers[0].surface.anisotropy.rotation = -7.0;
        m.alpha = AlphaMode::Mask { cutoff: 1.5 };
        m.layers[0].medium.absorption.distance = Some(0.25);
        let before = m.clone();
        assert!(sanitize_material(&mut m, &origins()).is_empty());
        assert_eq!(m, before);
        assert!(sanitize_material(&mut Material::default(), &Origins::default()).is_empty());
    }

    #[test]
    fn warnings_are_where_the_importer_read_the_value() {
        let mut m = full();
        m.layers.insert(0, Layer { name: "clearcoat".into(), ..Default::default() });
        m.layers[0].macro_.density = Param::Constant(3.0);
        m.layers[1].surface.roughness = Param::Texture(binding(-1.0));
        m.layers[1].medium.metalness = Param::Constant(2.0);
        m.emission = Param::Constant([-1.0, 0.0, 0.0]);
        if let Param::Texture(b) = &mut m.layers[1].surface.roughness {
            b.uv_transform = Some(UvTransform { offset: [f32::NAN, 0.0], ..Default::default() });
        }
        let mut o = Origins::new("material 0 (\"Wild\")", "/materials/0");
        o.set("layers/0/macro/density", "/materials/0/extensions/KHR_materials_clearcoat/clearcoatFactor", "clearcoatFactor");
        // A texture's factor is reported where its parameter was read.
        o.set("layers/1/surface/roughness", "/materials/0/pbrMetallicRoughness/roughnessFactor", "roughnessFactor");
        o.written("layers/1/medium", "/x/medium");
        let d = sanitize_material(&mut m, &o);
        let got: Vec<(&str, &str)> = d.iter().map(|d| (d.code.as_str(), d.location.as_str())).collect();
        assert_eq!(
            got,
            [
                ("parameter-out-of-range", "/materials/0/extensions/KHR_materials_clearcoat/clearcoatFactor"),
                ("parameter-out-of-range", "/materials/0/pbrMetallicRoughness/roughnessFactor"),
                ("parameter-bad-value", "/materials/0"),
                ("parameter-out-of-range", "/x/medium/metalness"),
                ("parameter-out-of-range", "/materials/0"),
            ]
        );
        assert!(d[0].message.contains("\"Wild\"") && d[0].message.contains("clearcoatFactor is 3"), "{}", d[0].message);
        assert!(d[2].message.contains("layer 1 (\"base\") surface.roughness.uv_transform.offset"), "{}", d[2].message);
        assert!(
            d[3].message.contains("layer 1 (\"base\") medium.metalness is 2, outside its range [0, 1]; clamped to 1"),
            "{}",
            d[3].message
        );
        assert!(d[4].message.contains("emission is [-1.0, 0.0, 0.0]"), "{}", d[4].message);
    }

    #[test]
    fn the_model_defaults_are_the_tables() {
        let (l, f, m) = (Layer::default(), ThinFilm::default(), Material::default());
        assert_eq!(l.surface.roughness, Param::Constant(ROUGHNESS.default));
        assert_eq!(l.macro_.density, Param::Constant(DENSITY.default));
        assert_eq!(l.medium.albedo, Param::Constant(ALBEDO.default));
        assert_eq!(l.medium.specular.ior, IOR);
        assert_eq!(f.ior, THIN_FILM_IOR.default);
        assert_eq!(m.emission, Param::Constant(EMISSION.default));
    }
}
