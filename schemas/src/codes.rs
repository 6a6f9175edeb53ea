//! The one table of issue codes: every importer diagnostic, the validator's checks,
//! `lacquer validate --list-rules` / `--explain` and every report format read it.
//!
//! Codes are glTF-Validator's own, verbatim, wherever the meaning is the same (its
//! `ISSUES.md`); UsdValidation's error identifiers verbatim for USD ([`usd_validation`]:
//! a family whose codes come from usd-core at run time); Lacquer's families (`GLTF_`, `USD_`,
//! `MAT_`, `LAYER_`, `TEX_`, `GEOM_`, `RENDER_`, `LQ_`) cover the rest. Codes are unique across families, so a code alone names a rule.
//! Emitters name rules by their constant (`codes::NODE_LOOP`), never by a string, so a
//! code that is not in the table does not compile; the importer's older kebab-case codes
//! are mapped onto the table by [`IMPORTER_CODES`] (a test greps the importer for them).

use serde::{Deserialize, Serialize};

use crate::Severity;

/// Which layer of an asset a rule is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Family {
    /// The glTF 2.0 specification: container, JSON, references, binary data.
    Gltf,
    /// USD stages: UsdValidation's identifiers, and Lacquer's own USD checks (`USD_`).
    Usd,
    /// Material parameters on the layered model.
    Material,
    /// Mapping a source material onto the layered model.
    Layer,
    /// Texture files and texels.
    Texture,
    /// Meshes, nodes, cameras and lights beyond the specification.
    Geometry,
    /// Shaders and rendered frames.
    Render,
    /// Lacquer itself: skipped checks, crashes, missing tools.
    Pipeline,
}

impl Family {
    pub fn name(self) -> &'static str {
        match self {
            Family::Gltf => "gltf",
            Family::Usd => "usd",
            Family::Material => "material",
            Family::Layer => "layer",
            Family::Texture => "texture",
            Family::Geometry => "geometry",
            Family::Render => "render",
            Family::Pipeline => "pipeline",
        }
    }
}

/// One issue code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rule {
    pub code: &'static str,
    pub family: Family,
    pub default_severity: Severity,
    /// One line (SARIF shortDescription).
    pub title: &'static str,
    /// What the rule finds and why it matters (SARIF fullDescription).
    pub description: &'static str,
    /// What to do about it.
    pub help: &'static str,
    /// A threshold judgement rather than a rule of a specification.
    pub heuristic: bool,
    /// Where the rule comes from: "glTF-Validator" for its codes kept verbatim, or the
    /// specification / reference behind a Lacquer rule.
    pub source: Option<&'static str>,
}

const GV: Option<&str> = Some("glTF-Validator");
const LACQUER: Option<&str> = None;
/// The PBR authoring guides behind the base colour and metalness heuristics.
const PBR_GUIDES: Option<&str> = Some(
    "Lacquer heuristic after Filament, Crafting physically based materials (Filament.md 4.8: non-metal base colour \
     30-240 sRGB tolerant, metallic almost binary) and the Adobe PBR Guide part 2",
);
const GLTF_TEXTURES: Option<&str> = Some(
    "Lacquer heuristic after glTF 2.0, 3.9 Materials (colour textures sRGB, data textures linear; normal textures \
     SHOULD NOT hold blue <= 0.5)",
);

macro_rules! rules {
    ($($code:ident: $family:ident, $severity:ident, $heuristic:literal, $source:expr,
        $title:literal, $description:literal, $help:literal;)*) => {
        $(
            pub const $code: Rule = Rule {
                code: stringify!($code),
                family: Family::$family,
                default_severity: Severity::$severity,
                title: $title,
                description: $description,
                help: $help,
                heuristic: $heuristic,
                source: $source,
            };
        )*
        /// Every rule, in the order of this file.
        pub static RULES: &[Rule] = &[$($code),*];
    };
}

rules! {
    IO_ERROR: Gltf, Error, false, GV,
        "A file cannot be read",
        "The asset, or a buffer or image it references, cannot be read: missing, unreadable, or a URI scheme that is not fetched.",
        "Ship the referenced file next to the asset, or embed it (GLB BIN chunk or data URI).";
    INVALID_JSON: Gltf, Error, false, GV,
        "The JSON does not parse",
        "The .gltf file or the GLB JSON chunk is not valid JSON (or not UTF-8).",
        "Re-export the asset; the message gives the parser's line and column.";
    INVALID_JSON_ROOT_OBJECT: Gltf, Error, false, GV,
        "The JSON root is not an object",
        "A glTF document is one JSON object; this one is an array, a string or a number.",
        "Re-export the asset as glTF 2.0.";
    TYPE_MISMATCH: Gltf, Error, false, GV,
        "A property has the wrong JSON type",
        "A property's value is not of the type the glTF 2.0 JSON schema gives it (e.g. a string where an integer is required).",
        "Fix the exporter or the file so that the property has the schema's type.";
    ARRAY_TYPE_MISMATCH: Gltf, Error, false, GV,
        "An array element has the wrong JSON type",
        "An element of an array property is not of the type the glTF 2.0 JSON schema requires.",
        "Fix the array so every element has the schema's type.";
    UNDEFINED_PROPERTY: Gltf, Error, false, GV,
        "A required property is missing",
        "The glTF 2.0 JSON schema requires this property and it is not defined.",
        "Add the property; the message names it.";
    UNEXPECTED_PROPERTY: Gltf, Warning, false, GV,
        "A property the schema does not define",
        "The object has a property that glTF 2.0 does not define; readers ignore it. Application data belongs in `extras`.",
        "Remove the property or move it into `extras`.";
    VALUE_NOT_IN_LIST: Gltf, Warning, false, GV,
        "A value is not one of the allowed values",
        "An enumerated property (componentType, type, mode, alphaMode, a sampler filter...) has a value the specification does not list.",
        "Use one of the values the message lists.";
    VALUE_NOT_IN_RANGE: Gltf, Error, false, GV,
        "A value is out of its range",
        "A numeric property is outside the range the glTF 2.0 JSON schema gives it (e.g. a negative count, a factor above 1).",
        "Bring the value into its range.";
    UNSATISFIED_DEPENDENCY: Gltf, Error, false, GV,
        "A property needs another one that is missing",
        "The glTF 2.0 schema makes this property depend on another (extensionsRequired on extensionsUsed, accessor.byteOffset on bufferView).",
        "Add the property it depends on, or remove it.";
    ARRAY_LENGTH_NOT_IN_LIST: Gltf, Error, false, GV,
        "An array has a length the schema does not allow",
        "An array property (a matrix, a colour factor, accessor min/max) has the wrong number of elements.",
        "Give the array the length the message names.";
    EMPTY_ENTITY: Gltf, Error, false, GV,
        "An array or object that must not be empty is empty",
        "The glTF 2.0 JSON schema requires at least one element here (e.g. `meshes[].primitives`, `scene.nodes` when present, `extensionsUsed`).",
        "Remove the empty property or fill it.";
    DUPLICATE_ELEMENTS: Gltf, Error, false, GV,
        "An array holds the same element twice",
        "An array whose elements must be unique (extensionsUsed, node children, scene nodes) repeats an element.",
        "Remove the duplicate.";
    INVALID_URI: Gltf, Error, false, GV,
        "A URI cannot be parsed",
        "A buffer or image URI is not a valid URI reference or data URI.",
        "Percent-encode the URI (RFC 3986) or embed the data.";
    UNKNOWN_ASSET_MAJOR_VERSION: Gltf, Error, false, GV,
        "The asset's major glTF version is not 2",
        "`asset.version` names a major version other than 2; a glTF 2.0 reader cannot read it.",
        "Convert the asset to glTF 2.0.";
    UNKNOWN_ASSET_MINOR_VERSION: Gltf, Warning, false, GV,
        "The asset's minor glTF version is newer than 2.0",
        "`asset.version` names a minor version this reader does not know; features of it may be ignored.",
        "Check that the asset does not depend on features newer than glTF 2.0.";
    UNRESOLVED_REFERENCE: Gltf, Error, false, GV,
        "An index points at nothing",
        "An index (an accessor, buffer view, node, material, texture...) is past the end of the array it refers to.",
        "Fix the index or add the missing object.";
    UNDECLARED_EXTENSION: Gltf, Error, false, GV,
        "An extension is used but not declared",
        "An `extensions` object names an extension that `extensionsUsed` does not list.",
        "Add the extension to `extensionsUsed`.";
    NON_REQUIRED_EXTENSION: Gltf, Error, false, GV,
        "An extension that must be required is not",
        "The extension cannot be optional (e.g. KHR_mesh_quantization, KHR_texture_basisu without a fallback) but `extensionsRequired` does not list it.",
        "Add the extension to `extensionsRequired`.";
    UNUSED_EXTENSION_REQUIRED: Gltf, Error, false, GV,
        "A required extension is not in extensionsUsed",
        "`extensionsRequired` lists an extension that `extensionsUsed` does not.",
        "List the extension in `extensionsUsed`, or drop it from `extensionsRequired`.";
    GLTF_EXT_DECLARED_UNUSED: Gltf, Info, false, LACQUER,
        "An extension is declared but never used",
        "`extensionsUsed` lists an extension that no `extensions` object in the asset names (glTF-Validator does not report this; glTF-Sample-Assets#164).",
        "Remove the extension from `extensionsUsed` (and `extensionsRequired`).";
    GLTF_EXT_REQUIRED_UNSUPPORTED: Gltf, Error, false, LACQUER,
        "A required extension Lacquer cannot import",
        "`extensionsRequired` lists an extension Lacquer's importer does not implement, so Lacquer refuses the asset (glTF-Validator reports only an informational UNSUPPORTED_EXTENSION).",
        "Export the asset without the extension (e.g. decompress Draco or meshopt data), or make it optional with a fallback.";
    GLTF_EXT_UNSUPPORTED: Gltf, Warning, false, LACQUER,
        "An optional extension Lacquer ignores",
        "`extensionsUsed` lists an extension Lacquer's importer does not implement; the asset imports, but that extension's data is ignored.",
        "Check that the asset looks right without the extension.";
    GLTF_URI_OUTSIDE_ASSET: Gltf, Error, false, LACQUER,
        "A buffer or image path leaves the asset's folder",
        "A relative URI climbs out of the asset's folder, is absolute, or resolves (through symbolic links) to a file outside it. Lacquer refuses to read it unless --allow-outside-textures is given; a packaged asset would lose the file.",
        "Copy the file into the asset's folder and reference it relatively.";
    GLB_INVALID_MAGIC: Gltf, Error, false, GV,
        "The GLB magic is wrong",
        "A binary glTF starts with the bytes `glTF`; this file does not.",
        "Re-export the asset as GLB.";
    GLB_INVALID_VERSION: Gltf, Error, false, GV,
        "The GLB version is not 2",
        "The GLB header's version field is not 2.",
        "Re-export the asset as glTF 2.0 binary.";
    GLB_LENGTH_TOO_SMALL: Gltf, Error, false, GV,
        "The GLB header's length is too small",
        "The GLB header declares a total length that cannot hold the header and a JSON chunk.",
        "Re-export the asset; the file is truncated or corrupted.";
    GLB_LENGTH_MISMATCH: Gltf, Error, false, GV,
        "The GLB header's length is not the file's",
        "The GLB header declares a total length that differs from the file's size.",
        "Re-export the asset; the file was truncated or has bytes appended.";
    GLB_CHUNK_LENGTH_UNALIGNED: Gltf, Error, false, GV,
        "A GLB chunk length is not a multiple of 4",
        "Every GLB chunk is padded to 4 bytes (JSON with spaces, BIN with zeros).",
        "Pad the chunk to a multiple of 4 bytes.";
    GLB_CHUNK_TOO_BIG: Gltf, Error, false, GV,
        "A GLB chunk does not fit the file",
        "A chunk's declared length runs past the GLB's declared length.",
        "Re-export the asset; the chunk header lies.";
    GLB_EMPTY_CHUNK: Gltf, Error, false, GV,
        "A GLB chunk has length 0",
        "A JSON chunk cannot be empty.",
        "Re-export the asset.";
    GLB_EMPTY_BIN_CHUNK: Gltf, Info, false, GV,
        "An empty BIN chunk",
        "An empty BIN chunk should be omitted.",
        "Drop the empty chunk.";
    GLB_DUPLICATE_CHUNK: Gltf, Error, false, GV,
        "A GLB chunk type appears twice",
        "A GLB holds one JSON chunk and at most one BIN chunk.",
        "Merge the chunks.";
    GLB_UNEXPECTED_FIRST_CHUNK: Gltf, Error, false, GV,
        "The first GLB chunk is not JSON",
        "The first chunk of a GLB must be the JSON chunk.",
        "Re-export the asset.";
    GLB_UNEXPECTED_BIN_CHUNK: Gltf, Error, false, GV,
        "The BIN chunk is not the second chunk",
        "A BIN chunk must directly follow the JSON chunk.",
        "Re-export the asset.";
    GLB_UNKNOWN_CHUNK_TYPE: Gltf, Warning, false, GV,
        "A GLB chunk of unknown type",
        "Readers skip chunks of unknown types; their data is lost to them.",
        "Remove the chunk unless a reader of yours needs it.";
    GLB_UNEXPECTED_END_OF_HEADER: Gltf, Error, false, GV,
        "The file ends inside the GLB header",
        "The file is shorter than the 12-byte GLB header.",
        "Re-export the asset; the file is truncated.";
    GLB_UNEXPECTED_END_OF_CHUNK_HEADER: Gltf, Error, false, GV,
        "The file ends inside a GLB chunk header",
        "A chunk header (8 bytes) is cut off by the end of the file.",
        "Re-export the asset; the file is truncated.";
    GLB_UNEXPECTED_END_OF_CHUNK_DATA: Gltf, Error, false, GV,
        "The file ends inside a GLB chunk",
        "A chunk's data is cut off by the end of the file.",
        "Re-export the asset; the file is truncated.";
    GLB_EXTRA_DATA: Gltf, Warning, false, GV,
        "Bytes after the end of the GLB",
        "The file holds bytes past the length the GLB header declares.",
        "Remove the trailing bytes.";
    BUFFER_MISSING_GLB_DATA: Gltf, Error, false, GV,
        "A buffer refers to a GLB BIN chunk that is missing",
        "The first buffer of a GLB has no URI, so its data is the BIN chunk, and the file has none (or it is not a GLB).",
        "Add the BIN chunk or give the buffer a URI.";
    BUFFER_GLB_CHUNK_TOO_BIG: Gltf, Warning, false, GV,
        "The BIN chunk is larger than its buffer",
        "The BIN chunk holds more than 3 padding bytes past the buffer's byteLength.",
        "Set the buffer's byteLength to the chunk's data length.";
    BUFFER_BYTE_LENGTH_MISMATCH: Gltf, Error, false, GV,
        "A buffer holds fewer bytes than it declares",
        "The data behind a buffer (file, data URI or BIN chunk) is shorter than its byteLength.",
        "Fix byteLength or ship the whole buffer.";
    BUFFER_VIEW_TOO_LONG: Gltf, Error, false, GV,
        "A buffer view runs past its buffer",
        "byteOffset + byteLength of the buffer view exceed the buffer's byteLength.",
        "Fix the buffer view's range.";
    BUFFER_VIEW_TOO_BIG_BYTE_STRIDE: Gltf, Error, false, GV,
        "A buffer view's stride exceeds its length",
        "The buffer view's byteStride is greater than its byteLength.",
        "Fix byteStride.";
    ACCESSOR_TOO_LONG: Gltf, Error, false, GV,
        "An accessor runs past its buffer view",
        "The accessor's byteOffset plus the bytes of `count` elements at the view's stride exceed the buffer view's byteLength.",
        "Fix the accessor's count or byteOffset, or the buffer view.";
    ACCESSOR_OFFSET_ALIGNMENT: Gltf, Error, false, GV,
        "An accessor's offset is not aligned to its component size",
        "accessor.byteOffset must be a multiple of the size of its componentType.",
        "Align the accessor's byteOffset.";
    ACCESSOR_TOTAL_OFFSET_ALIGNMENT: Gltf, Error, false, GV,
        "An accessor's start in its buffer is not aligned",
        "accessor.byteOffset + bufferView.byteOffset must be a multiple of the size of the componentType.",
        "Align the buffer view or the accessor.";
    ACCESSOR_SMALL_BYTESTRIDE: Gltf, Error, false, GV,
        "A buffer view's stride is smaller than the accessor's element",
        "The referenced buffer view's byteStride is less than one element of the accessor.",
        "Fix byteStride.";
    ACCESSOR_INDEX_OOB: Gltf, Error, false, GV,
        "An index names a vertex that does not exist",
        "An element of a primitive's indices accessor is not less than the vertex count of its attributes.",
        "Fix the indices or the attribute accessors.";
    ACCESSOR_INVALID_FLOAT: Gltf, Error, false, GV,
        "NaN or infinity in accessor data",
        "A float accessor holds NaN or an infinity.",
        "Fix the exporter; renderers cannot draw such vertices.";
    ACCESSOR_MIN_MISMATCH: Gltf, Error, false, GV,
        "accessor.min is not the data's minimum",
        "A component of accessor.min differs from the actual minimum of the data.",
        "Recompute accessor.min from the data.";
    ACCESSOR_MAX_MISMATCH: Gltf, Error, false, GV,
        "accessor.max is not the data's maximum",
        "A component of accessor.max differs from the actual maximum of the data.",
        "Recompute accessor.max from the data.";
    ACCESSOR_ELEMENT_OUT_OF_MIN_BOUND: Gltf, Error, false, GV,
        "Accessor data below accessor.min",
        "Elements of the accessor are less than the declared minimum.",
        "Recompute accessor.min from the data.";
    ACCESSOR_ELEMENT_OUT_OF_MAX_BOUND: Gltf, Error, false, GV,
        "Accessor data above accessor.max",
        "Elements of the accessor are greater than the declared maximum.",
        "Recompute accessor.max from the data.";
    ACCESSOR_VECTOR3_NON_UNIT: Gltf, Error, false, GV,
        "A normal or tangent is not of unit length",
        "A NORMAL or TANGENT (xyz) vector's length differs from 1 by more than glTF-Validator's tolerance (0.00674, about 8-bit quantisation).",
        "Normalise the vectors.";
    ACCESSOR_INVALID_SIGN: Gltf, Error, false, GV,
        "A tangent's w is not 1 or -1",
        "TANGENT.w gives the bitangent's handedness and must be exactly 1.0 or -1.0.",
        "Write w as +1 or -1.";
    MESH_PRIMITIVE_POSITION_ACCESSOR_WITHOUT_BOUNDS: Gltf, Error, false, GV,
        "A POSITION accessor without min and max",
        "The specification requires accessor.min and accessor.max on every POSITION accessor (bounds for culling).",
        "Write min and max on the POSITION accessor.";
    MESH_PRIMITIVE_NO_POSITION: Gltf, Warning, false, GV,
        "A primitive without POSITION",
        "The primitive has no POSITION attribute; renderers draw nothing for it.",
        "Add positions or remove the primitive.";
    MESH_PRIMITIVE_UNEQUAL_ACCESSOR_COUNT: Gltf, Error, false, GV,
        "A primitive's attributes differ in count",
        "Every attribute accessor of a primitive must have the same count (one element per vertex).",
        "Fix the attribute accessors' counts.";
    MESH_PRIMITIVE_ATTRIBUTES_ACCESSOR_INVALID_FORMAT: Gltf, Error, false, GV,
        "An attribute accessor of the wrong format",
        "A vertex attribute's accessor has a type or component type the specification does not allow for its semantic (POSITION, NORMAL and TANGENT are float VEC3 / VEC4 unless KHR_mesh_quantization is used; TEXCOORD, COLOR, JOINTS and WEIGHTS have their own lists).",
        "Write the attribute in one of the allowed formats.";
    MESH_PRIMITIVE_INDICES_ACCESSOR_INVALID_FORMAT: Gltf, Error, false, GV,
        "An indices accessor of the wrong format",
        "Indices must be SCALAR accessors of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT.",
        "Write the indices as unsigned scalars.";
    NODE_LOOP: Gltf, Error, false, GV,
        "A node is its own ancestor",
        "Following `children` from this node leads back to it: the node hierarchy must be a forest.",
        "Break the cycle in `children`.";
    NODE_PARENT_OVERRIDE: Gltf, Error, false, GV,
        "A node has two parents",
        "The node is listed in the `children` of more than one node; glTF nodes have at most one parent.",
        "Instance the mesh on a second node instead of sharing the node.";
    SCENE_NON_ROOT_NODE: Gltf, Error, false, GV,
        "A scene lists a node that has a parent",
        "scene.nodes must name root nodes only.",
        "List the node's root ancestor instead.";
    LAYER_MAPPING_LOSSY: Layer, Warning, false, LACQUER,
        "A source parameter is approximated on the layered model",
        "The importer could not map a parameter, extension, texture wiring or light exactly onto Lacquer's model; the message says what was approximated or dropped.",
        "Check the render; express the material natively (LACQUER_materials_layered) if the approximation matters.";
    MAT_PARAMETER_OUT_OF_RANGE: Material, Warning, false, LACQUER,
        "A material parameter outside its range was clamped",
        "A material parameter (factor, IOR, roughness...) is outside the range its specification gives; the importer clamped it.",
        "Author the value inside its range.";
    MAT_PARAMETER_INVALID: Material, Warning, false, LACQUER,
        "A material parameter that is not a value of its type",
        "A material parameter is not a finite number or not one of its names; the importer used the default.",
        "Fix the parameter's value.";
    MAT_BASE_COLOR_TOO_DARK: Material, Warning, true, PBR_GUIDES,
        "A non-metal base colour darker than any real material",
        "A dielectric's base colour (factor times texture, sRGB-encoded) has its brightest channel under 30 sRGB (the tolerant floor of Filament and the Adobe PBR guide; charcoal measures about 0.02 linear, 39 sRGB), as a constant or over more than 25 % of the texels. It renders as a black hole under any light.",
        "Raise the base colour to at least 30 sRGB (50 for a strict range), or make the material a metal if it is one.";
    MAT_BASE_COLOR_TOO_BRIGHT: Material, Warning, true, PBR_GUIDES,
        "A non-metal base colour brighter than any real material",
        "A dielectric's base colour has its brightest channel above 240 sRGB (fresh snow measures about 0.81 linear, 232 sRGB), as a constant or over more than 25 % of the texels: it reflects more diffuse light than any real non-metal and looks self-lit.",
        "Keep non-metal base colours at or under 240 sRGB.";
    MAT_METALLIC_FRACTIONAL: Material, Warning, true, PBR_GUIDES,
        "Metalness neither 0 nor 1 over a large area",
        "Metalness is almost binary: intermediate values are for the transitions between a metal and a dielectric (rust, dust). A constant metalness in (0.05, 0.95), or more than 25 % of a metalness texture's texels there, describes no real material.",
        "Author metalness as 0 or 1 and keep grey values for the transitions.";
    MAT_IOR_OUT_OF_RANGE: Material, Warning, true, Some("Lacquer heuristic: KHR_materials_ior (ior >= 1, or 0); water 1.33, glass 1.5, diamond 2.42"),
        "An index of refraction outside the range of real dielectrics",
        "A layer's IOR is above 3: real dielectrics lie between 1.33 (water) and 2.42 (diamond), and above 3 the interface reflects more than 25 % at normal incidence, which no dielectric medium does (a metal is metalness 1, not a high IOR).",
        "Use the measured IOR of the material (1.5 when unsure).";
    MAT_ROUGHNESS_ZERO: Material, Warning, true, Some("Lacquer heuristic: a GGX roughness of 0 is a mirror (a delta lobe)"),
        "Roughness 0 over most of the substrate",
        "The substrate's roughness is exactly 0, as a constant or over more than half of its texture's texels: a perfect mirror, which aliases and sparkles in a turntable and is rarely what was meant (an empty green channel of a metallicRoughness texture reads as 0).",
        "Check the roughness texture's channel; give polished surfaces a small roughness (0.05 or more).";
    LAYER_ENERGY_GAIN: Layer, Error, false, Some("Lacquer: a white furnace of the layered model by the reference renderer"),
        "A layer stack that reflects more light than it receives",
        "Under a uniform white environment (a white furnace), with emission off, the material returns more than the light falling on it at some angle: the reference renderer's random walk through the layer stack, on a sphere, measured per band of viewing angle. No physical material does this; in a render it glows.",
        "Bring colours and weights into their ranges (albedo, specular colour and sheen colour at most 1).";
    KHR_MATERIALS_VOLUME_NO_TRANSMISSION: Material, Warning, false, GV,
        "KHR_materials_volume without transmission",
        "A volume has no effect without KHR_materials_transmission or KHR_materials_diffuse_transmission on the same material.",
        "Add transmission or remove the volume.";
    TEX_UNREADABLE: Texture, Warning, false, LACQUER,
        "A texture cannot be read or decoded",
        "A texture file is missing, unreadable, refused or of a size that does not match; the importer used the fallback.",
        "Ship the texture next to the asset in a format Lacquer decodes (PNG, JPEG, TGA, HDR, EXR).";
    TEX_COLORSPACE_MISMATCH: Texture, Warning, true, GLTF_TEXTURES,
        "A texture's colour space does not fit the slot that reads it",
        "A data texture (normal, roughness, metalness, occlusion, weights) is decoded as sRGB, or a colour texture (base colour, emission, sheen or specular colour) stored in an 8-bit format is decoded as linear although 8-bit colour images are sRGB-encoded: its colours come out too dark or too bright, and data comes out bent.",
        "Tag the texture with the colour space of its slot (USD: inputs:sourceColorSpace raw for data, sRGB for 8-bit colour).";
    TEX_NORMAL_MAP_INVALID: Texture, Warning, true, GLTF_TEXTURES,
        "A normal map that is not a tangent-space unit-vector map",
        "Decoded as n = 2 * texel - 1, more than 5 % of the normal map's texels are not unit length (off by more than 0.1), or its blue channel's mean is under 0.5 (a tangent-space normal points out of the surface, blue above 0.5; an object-space or bump map does not).",
        "Bake a tangent-space normal map, normalised, stored linear.";
    TEX_NORMAL_MAP_LOOKS_SRGB: Texture, Warning, true, GLTF_TEXTURES,
        "A normal map decoded with the wrong transfer function",
        "The normal map's texels are not unit vectors as decoded, and they are when decoded with the other transfer function (sRGB instead of linear, or the reverse): the flat normal (128, 128, 255) decoded as sRGB is (-0.57, -0.57, 1).",
        "Tag the normal map linear (USD: inputs:sourceColorSpace = raw), or re-save it without the sRGB conversion.";
    GEOM_PRIMITIVE_SKIPPED: Geometry, Warning, false, LACQUER,
        "Geometry the importer skips or repairs",
        "A primitive or mesh is empty, not made of triangles, has faces or primvars that make no sense; the importer skipped or repaired it.",
        "Fix the mesh in the DCC tool and re-export.";
    GEOM_TANGENTS_FAILED: Geometry, Warning, false, LACQUER,
        "Tangents could not be generated",
        "MikkTSpace could not generate tangents for a normal-mapped mesh (degenerate UVs); an arbitrary frame is used.",
        "Give the mesh non-degenerate UVs or export tangents.";
    GEOM_NODE_REVISITED: Geometry, Warning, false, LACQUER,
        "A node is reached twice",
        "The importer reached a node twice while walking the scene (a cycle or a shared child) and drew it once.",
        "Fix the node hierarchy (see NODE_LOOP and NODE_PARENT_OVERRIDE).";
    USD_GPRIM_UNBOUND: Usd, Warning, false, LACQUER,
        "A gprim that binds no material",
        "A visible Gprim has no material binding (UsdShadeMaterialBindingAPI's ComputeBoundMaterial is empty), on itself, its GeomSubsets or any ancestor: it renders with the fallback material, in Lacquer as in every other renderer.",
        "Bind a material to the gprim or an ancestor (material:binding with MaterialBindingAPI applied).";
    USD_PRIMVAR_MISSING: Usd, Error, false, LACQUER,
        "A texture reads a primvar the mesh lacks",
        "A primvar reader in the bound material (UsdPrimvarReader_float2 varname, MaterialX texcoord or geompropvalue) names texture coordinates the gprim has no primvar for, on itself or inherited: every texture it feeds is sampled at (0, 0), one colour over the whole surface.",
        "Author the primvar (usually primvars:st) on the mesh, or point the reader's varname at the one it has.";
    USD_VARIANTS_CAPPED: Usd, Warning, false, LACQUER,
        "Not every variant was validated",
        "`--usd-variants all` validates each variant of every variant set on the default prim's tree, one at a time, and stops at `--max-variants`: the variants past the cap (named in the message) were not validated.",
        "Raise --max-variants, or validate the variants left out with --variant SET=NAME.";
    RENDER_SHADER_COMPILE_FAILED: Render, Error, false, LACQUER,
        "A material's shader cannot be built",
        "The WGSL Lacquer generates for the material does not generate or does not pass naga's parser and validator (no GPU needed): `lacquer render` and `compile` fail on it.",
        "Report the asset to Lacquer's developers with the message; the material's values are the likely cause.";
    RENDER_NAN_PIXELS: Render, Error, false, LACQUER,
        "A rendered frame has NaN, infinite or negative pixels",
        "A small turntable of the asset (on the GPU adapter) has pixels that are not finite, non-negative numbers: a material or mesh yields NaN (zero-length normals, degenerate tangents, a division by zero) and the frame is unusable.",
        "The pixel location names the frame and where; check the normals, tangents and material values of what is drawn there.";
    RENDER_EMPTY_FRAME: Render, Error, false, LACQUER,
        "The asset does not appear in its turntable",
        "Every frame of a small turntable framed on the asset's bounds covers no pixel of the asset: usually a wrong upAxis or metersPerUnit (the asset is far too small or too large), or nothing drawable.",
        "Check the stage's upAxis and metersPerUnit (glTF: metres, Y up) and that the meshes are visible.";
    LQ_FEATURE_UNSUPPORTED: Pipeline, Warning, false, LACQUER,
        "A scene element Lacquer does not render",
        "A camera or light of a kind Lacquer does not support is skipped.",
        "Nothing in the asset is wrong; Lacquer's renders leave the element out.";
    LQ_IMPORT_REFUSED: Pipeline, Error, false, LACQUER,
        "Lacquer's importer refuses the asset",
        "The importer stopped on this asset (the message is its error); `lacquer render` and `compile` fail on it with exit code 3.",
        "Fix the problem the message names; the spec-layer issues usually say more.";
    LQ_INTERNAL_ERROR: Pipeline, Error, false, LACQUER,
        "A check crashed on this asset",
        "A check panicked on this asset. The other inputs were still validated; the run exits with 3.",
        "Report the asset to Lacquer's developers.";
    LQ_CHECK_SKIPPED: Pipeline, Hint, false, LACQUER,
        "A check did not run",
        "A check could not run on this asset (no buffers to read, no tool, or not implemented for this format yet); it is reported, never silently passed.",
        "The message says what is missing.";
    LQ_BRIDGE_UNAVAILABLE: Pipeline, Error, false, LACQUER,
        "The USD bridge cannot run",
        "USD input needs Python with usd-core; it is missing or the bridge failed. The run exits with 3.",
        "Install usd-core (scripts/setup) or set LACQUER_PYTHON.";
    LQ_IMPORT_DIAGNOSTIC: Pipeline, Warning, false, LACQUER,
        "An importer diagnostic without a rule of its own",
        "The importer reported something that the code table does not map (a test keeps this from happening).",
        "Report it to Lacquer's developers.";
}

/// The importer's diagnostic codes (`Diagnostic::code`) and the rule each reports as.
/// A test greps the importer's source for every code it emits and checks it is here.
pub static IMPORTER_CODES: &[(&str, Rule)] = &[
    ("accessor-bounds-missing", MESH_PRIMITIVE_POSITION_ACCESSOR_WITHOUT_BOUNDS),
    ("unsupported-extension", GLTF_EXT_UNSUPPORTED),
    ("parameter-out-of-range", MAT_PARAMETER_OUT_OF_RANGE),
    ("extension-bad-value", MAT_PARAMETER_INVALID),
    ("parameter-bad-value", MAT_PARAMETER_INVALID),
    ("volume-without-transmission", KHR_MATERIALS_VOLUME_NO_TRANSMISSION),
    ("extension-ignored", LAYER_MAPPING_LOSSY),
    ("extension-overridden", LAYER_MAPPING_LOSSY),
    ("unlit-approximated", LAYER_MAPPING_LOSSY),
    ("coat-color-ignored", LAYER_MAPPING_LOSSY),
    ("weight-texture-approximated", LAYER_MAPPING_LOSSY),
    ("subsurface-mix-approximated", LAYER_MAPPING_LOSSY),
    ("displacement-ignored", LAYER_MAPPING_LOSSY),
    ("texture-channels-approximated", LAYER_MAPPING_LOSSY),
    ("texture-bias-ignored", LAYER_MAPPING_LOSSY),
    ("texture-wrap-approximated", LAYER_MAPPING_LOSSY),
    ("texture-output-unknown", LAYER_MAPPING_LOSSY),
    ("connection-unsupported", LAYER_MAPPING_LOSSY),
    ("uv-source-unsupported", LAYER_MAPPING_LOSSY),
    ("uv-set-extra", LAYER_MAPPING_LOSSY),
    ("normal-encoding", LAYER_MAPPING_LOSSY),
    ("normal-encoding-approximated", LAYER_MAPPING_LOSSY),
    ("shader-unsupported", LAYER_MAPPING_LOSSY),
    ("light-approximated", LAYER_MAPPING_LOSSY),
    ("subdivision-not-applied", LAYER_MAPPING_LOSSY),
    ("dome-light-extra", LAYER_MAPPING_LOSSY),
    ("dome-light-format", LAYER_MAPPING_LOSSY),
    ("colorspace-unknown", LAYER_MAPPING_LOSSY),
    ("dome-light-untextured", LAYER_MAPPING_LOSSY),
    ("dome-light-texture-missing", TEX_UNREADABLE),
    ("texture-missing", TEX_UNREADABLE),
    ("texture-unreadable", TEX_UNREADABLE),
    ("texture-refused", TEX_UNREADABLE),
    ("texture-size-mismatch", TEX_UNREADABLE),
    ("primitive-mode-unsupported", GEOM_PRIMITIVE_SKIPPED),
    ("primitive-no-positions", MESH_PRIMITIVE_NO_POSITION),
    ("primitive-partial-triangle", GEOM_PRIMITIVE_SKIPPED),
    ("mesh-empty", GEOM_PRIMITIVE_SKIPPED),
    ("mesh-invalid", GEOM_PRIMITIVE_SKIPPED),
    ("mesh-degenerate-faces", GEOM_PRIMITIVE_SKIPPED),
    ("primvar-invalid", GEOM_PRIMITIVE_SKIPPED),
    ("subset-invalid", GEOM_PRIMITIVE_SKIPPED),
    ("tangents-failed", GEOM_TANGENTS_FAILED),
    ("tangents-ignored", LAYER_MAPPING_LOSSY),
    ("texcoord-set-unsupported", LQ_FEATURE_UNSUPPORTED),
    ("texture-extension-fallback", LQ_FEATURE_UNSUPPORTED),
    ("node-revisited", GEOM_NODE_REVISITED),
    ("camera-orthographic", LQ_FEATURE_UNSUPPORTED),
    ("camera-invalid", LQ_FEATURE_UNSUPPORTED),
    ("light-unsupported", LQ_FEATURE_UNSUPPORTED),
    ("lights-dropped", LQ_FEATURE_UNSUPPORTED),
    ("resources-missing", IO_ERROR),
    // The USD bridge's MaterialX translation (importer/usd_bridge/).
    ("mtlx-node-unsupported", LAYER_MAPPING_LOSSY),
    ("mtlx-material-no-surface", LAYER_MAPPING_LOSSY),
    ("mtlx-fileprefix-repeated", LAYER_MAPPING_LOSSY),
    ("mtlx-unreadable", IO_ERROR),
    ("mtlx-missing", IO_ERROR),
];

/// Where UsdValidation's rules come from.
pub const USD_VALIDATION_SOURCE: &str = "OpenUSD UsdValidation (usd-core's registered validators)";

/// UsdValidation's rules seen so far in this process: one per error identifier.
static USD_RULES: std::sync::Mutex<Vec<&'static Rule>> = std::sync::Mutex::new(Vec::new());

/// The rule of a UsdValidation error, its identifier verbatim as the code
/// (`usdValidation:StageMetadataChecker.MissingDefaultPrim`): usd-core registers its
/// validators at run time, so their rules are made the first time one reports, with the
/// validator's name as the title and its documentation as the description. Bounded by the
/// validators usd-core has (a few dozen identifiers), so the rules live for the process.
pub fn usd_validation(identifier: &str, validator: &str, doc: &str, severity: Severity) -> &'static Rule {
    let mut rules = USD_RULES.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(r) = rules.iter().find(|r| r.code == identifier) {
        return r;
    }
    let leak = |s: String| -> &'static str { Box::leak(s.into_boxed_str()) };
    let title = if validator.is_empty() { identifier.to_string() } else { format!("UsdValidation: {validator}") };
    let doc = doc.trim();
    let rule: &'static Rule = Box::leak(Box::new(Rule {
        code: leak(identifier.to_string()),
        family: Family::Usd,
        default_severity: severity,
        title: leak(title),
        description: leak(if doc.is_empty() {
            format!("usd-core's validator {validator} reports this.")
        } else {
            doc.to_string()
        }),
        help: "The message names the prim or layer; usdchecker reports the same error.",
        heuristic: false,
        source: Some(USD_VALIDATION_SOURCE),
    }));
    rules.push(rule);
    rule
}

/// The rule with this code: the table's, or a UsdValidation identifier reported in this run.
pub fn rule(code: &str) -> Option<&'static Rule> {
    RULES.iter().find(|r| r.code == code).or_else(|| {
        let rules = USD_RULES.lock().unwrap_or_else(|p| p.into_inner());
        rules.iter().find(|r| r.code == code).copied()
    })
}

/// The rule a [`crate::Diagnostic`]'s code reports as: a table code itself, or one of the
/// importer's codes in [`IMPORTER_CODES`].
pub fn for_diagnostic(code: &str) -> &'static Rule {
    rule(code).or_else(|| IMPORTER_CODES.iter().find(|(c, _)| *c == code).map(|(_, r)| r)).unwrap_or(&LQ_IMPORT_DIAGNOSTIC)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_unique_and_upper_snake_case() {
        let mut seen = std::collections::BTreeSet::new();
        for r in RULES {
            assert!(seen.insert(r.code), "{} twice", r.code);
            assert!(r.code.chars().all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_'), "{}", r.code);
            assert!(!r.title.is_empty() && !r.description.is_empty() && !r.help.is_empty(), "{}", r.code);
            assert!(r.title.len() <= 1024 && !r.title.ends_with('.'), "{}: SARIF short description", r.code);
        }
    }

    #[test]
    fn lacquer_codes_carry_a_family_prefix_and_gltf_validator_codes_are_its_own() {
        for r in RULES {
            let prefixed =
                ["GLTF_", "USD_", "MAT_", "LAYER_", "TEX_", "GEOM_", "RENDER_", "LQ_"].iter().any(|p| r.code.starts_with(p));
            assert_eq!(r.source != GV, prefixed, "{}: Lacquer's own codes and only they carry a family prefix", r.code);
            assert_eq!(
                r.heuristic,
                r.source.is_some_and(|s| s.contains("heuristic")),
                "{}: heuristics name themselves",
                r.code
            );
        }
    }

    #[test]
    fn importer_codes_map_to_distinct_kebab_codes() {
        let mut seen = std::collections::BTreeSet::new();
        for (c, r) in IMPORTER_CODES {
            assert!(seen.insert(c), "{c} twice");
            assert_eq!(rule(r.code), Some(r), "{c}");
            assert_eq!(for_diagnostic(c), r);
        }
        assert_eq!(for_diagnostic("NODE_LOOP"), &NODE_LOOP);
        assert_eq!(for_diagnostic("no-such-code"), &LQ_IMPORT_DIAGNOSTIC);
    }

    #[test]
    fn usd_validation_identifiers_are_codes_verbatim_made_once() {
        let id = "usdValidation:StageMetadataChecker.MissingDefaultPrim";
        assert_eq!(rule(id), None);
        let r = usd_validation(id, "usdValidation:StageMetadataChecker", "Stages must have a defaultPrim.", Severity::Error);
        assert_eq!((r.code, r.family, r.default_severity), (id, Family::Usd, Severity::Error));
        assert_eq!(r.description, "Stages must have a defaultPrim.");
        assert!(std::ptr::eq(r, usd_validation(id, "", "", Severity::Warning)), "one rule per identifier");
        assert_eq!(rule(id), Some(r));
    }
}
