//! Import errors. Every message starts with the file it is about.

/// Why an import failed. `Display` always names the file and the problem.
#[derive(thiserror::Error, Debug)]
pub enum ImportError {
    /// The file itself could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// Neither GLB (magic "glTF") nor a JSON object.
    #[error("{file}: not a glTF file (no GLB magic \"glTF\" and not a JSON object)")]
    NotGltf { file: String },
    /// The GLB container is malformed (header or chunk lengths).
    #[error("{file}: broken GLB: {problem}")]
    Glb { file: String, problem: String },
    /// The JSON does not parse as glTF.
    #[error("{file}: invalid glTF JSON: {problem}")]
    Json { file: String, problem: String },
    /// The glTF parses but breaks the specification (dangling indices, bad enums...).
    #[error("{file}: invalid glTF: {problem}")]
    Invalid { file: String, problem: String },
    /// The asset breaks a structure rule that makes it unreadable as glTF 2.0 (an unknown
    /// major version, a node loop, a node with two parents: `crate::structure`);
    /// `problem` lists each as glTF-Validator's code, JSON pointer and message.
    #[error("{file}: invalid glTF: {problem}")]
    Structure { file: String, problem: String },
    /// `extensionsRequired` names an extension this importer does not implement.
    #[error("{file}: requires extension {extension}, which this importer does not support")]
    UnsupportedRequiredExtension { file: String, extension: String },
    /// A file the asset names breaks the file-access policy (`crate::access`): it resolves
    /// outside the asset's folder and every allowed root, to something that is not a
    /// regular file, or holds more bytes than the limit; or (a USD texture) its image is
    /// over a resource limit (its header's size, the asset's texture memory). `problem`
    /// says which, where, and the flag that raises a limit.
    #[error("{file}: {what} refers to \"{uri}\", which is refused: {problem}")]
    Refused { file: String, what: String, uri: String, problem: String },
    /// A buffer or image referenced by the file could not be resolved.
    #[error("{file}: cannot read {what} \"{uri}\": {problem}")]
    Resource { file: String, what: String, uri: String, problem: String },
    /// An image could not be decoded.
    #[error("{file}: cannot decode {what}: {problem}")]
    Image { file: String, what: String, problem: String },
    /// A native material document (lacquer_schema::MaterialDocument) that does not parse
    /// or breaks the model's rules; `problem` starts with the JSON pointer.
    #[error("{file}: invalid Lacquer material document: {problem}")]
    Native { file: String, problem: String },
    /// Geometry data that lies: ranges outside buffers, indices out of range, NaN...
    #[error("{file}: {problem}")]
    Data { file: String, problem: String },
    /// USD needs Python with usd-core and this machine has neither (the message says what
    /// to install).
    #[error("{file}: cannot read USD: {problem}")]
    UsdToolMissing { file: String, problem: String },
    /// The USD bridge crashed, timed out or broke the protocol.
    #[error("{file}: the USD bridge failed: {problem}")]
    UsdBridge { file: String, problem: String },
    /// usd-core cannot open the stage (its own message), or a variant selection does not exist.
    #[error("{file}: USD cannot open the stage: {problem}")]
    UsdStage { file: String, problem: String },
    /// The stage opens but its content breaks the model's rules.
    #[error("{file}: invalid USD content: {problem}")]
    UsdContent { file: String, problem: String },
    /// `--variant NAME` names a material variant the asset does not have.
    #[error("{file}: no material variant \"{name}\" (KHR_materials_variants); the asset has {available}")]
    UnknownVariant { file: String, name: String, available: String },
    /// The gltf crate (or another dependency) panicked on this input.
    #[error("{file}: internal parser panic: {message}")]
    Panic { file: String, message: String },
}

impl ImportError {
    /// An external tool (Python, usd-core, the bridge) is missing or failed, rather than
    /// the input being bad.
    pub fn is_tool_failure(&self) -> bool {
        matches!(self, ImportError::UsdToolMissing { .. } | ImportError::UsdBridge { .. })
    }

    /// The file the error is about.
    pub fn file(&self) -> &str {
        match self {
            ImportError::Io { file, .. }
            | ImportError::NotGltf { file }
            | ImportError::Glb { file, .. }
            | ImportError::Json { file, .. }
            | ImportError::Invalid { file, .. }
            | ImportError::Structure { file, .. }
            | ImportError::UnsupportedRequiredExtension { file, .. }
            | ImportError::Refused { file, .. }
            | ImportError::Resource { file, .. }
            | ImportError::Image { file, .. }
            | ImportError::Native { file, .. }
            | ImportError::Data { file, .. }
            | ImportError::UsdToolMissing { file, .. }
            | ImportError::UsdBridge { file, .. }
            | ImportError::UsdStage { file, .. }
            | ImportError::UsdContent { file, .. }
            | ImportError::UnknownVariant { file, .. }
            | ImportError::Panic { file, .. } => file,
        }
    }
}

impl ImportError {
    /// The error for a file the user named (`what`: the asset, the environment) that
    /// `crate::access` would not open: a read error, or a refusal naming the file itself.
    pub fn from_named(file: &str, what: &str, refusal: crate::access::Refusal) -> Self {
        match refusal {
            crate::access::Refusal::Io { error, .. } => ImportError::Io { file: file.to_string(), source: error },
            r => ImportError::Refused { file: file.into(), what: what.into(), uri: file.into(), problem: r.to_string() },
        }
    }

    /// The error for `what` (at `uri`, as the asset writes it) that `crate::access` would not
    /// open: a refusal, or a read error when it does not resolve.
    pub fn from_refusal(file: &str, what: &str, uri: &str, refusal: crate::access::Refusal) -> Self {
        let (file, what, uri) = (file.to_string(), what.to_string(), crate::shorten(uri));
        match refusal {
            crate::access::Refusal::Io { .. } => ImportError::Resource { file, what, uri, problem: refusal.to_string() },
            _ => ImportError::Refused { file, what, uri, problem: refusal.to_string() },
        }
    }
}
