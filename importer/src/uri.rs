//! URIs of buffers and images: `data:` URIs and relative paths, percent-decoded, kept
//! inside the asset's folder unless the caller allows otherwise. Public so that the
//! validator resolves them exactly as the importer does.

use std::path::{Component, Path, PathBuf};

use base64::Engine as _;

/// Percent-decoding (RFC 3986); invalid escapes are kept as written.
pub fn percent_decode(s: &str) -> Vec<u8> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            let hex = |c: u8| (c as char).to_digit(16);
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    out
}

/// Decodes a `data:` URI's payload; None when `uri` is not a data URI.
pub fn decode_data_uri(uri: &str) -> Option<Result<Vec<u8>, String>> {
    let rest = uri.strip_prefix("data:")?;
    let Some((header, payload)) = rest.split_once(',') else {
        return Some(Err("data URI has no ',' before its payload".into()));
    };
    if header.split(';').any(|p| p.eq_ignore_ascii_case("base64")) {
        let cleaned: String = payload.chars().filter(|c| !c.is_ascii_whitespace()).collect();
        let cleaned = String::from_utf8_lossy(&percent_decode(&cleaned)).into_owned();
        let engine = base64::engine::GeneralPurpose::new(
            &base64::alphabet::STANDARD,
            base64::engine::GeneralPurposeConfig::new()
                .with_decode_padding_mode(base64::engine::DecodePaddingMode::Indifferent),
        );
        Some(engine.decode(cleaned.as_bytes()).map_err(|e| format!("bad base64 in data URI: {e}")))
    } else {
        Some(Ok(percent_decode(payload)))
    }
}

/// Where a relative URI points, or why it may not be followed.
pub enum Resolved {
    File(PathBuf),
    Outside,
    Unsupported(String),
}

/// Resolves a (non-data) URI against the asset's folder.
pub fn resolve_path(base_dir: &Path, uri: &str, allow_outside: bool) -> Resolved {
    // A scheme ("http:", "file:") is something we do not fetch.
    if let Some(colon) = uri.find(':') {
        let scheme = &uri[..colon];
        let is_scheme = !scheme.is_empty()
            && scheme.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
            && scheme.chars().all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c));
        // A one-letter "scheme" is a Windows drive letter: an absolute path.
        if is_scheme && scheme.len() > 1 {
            return Resolved::Unsupported(format!("URI scheme \"{scheme}:\" is not supported"));
        }
    }
    let decoded = match String::from_utf8(percent_decode(uri)) {
        Ok(s) => s,
        Err(_) => return Resolved::Unsupported("percent-decoded URI is not UTF-8".into()),
    };
    let rel = Path::new(&decoded);
    let is_absolute =
        rel.is_absolute() || decoded.starts_with('/') || decoded.starts_with('\\') || decoded.as_bytes().get(1) == Some(&b':');
    if is_absolute {
        return if allow_outside { Resolved::File(rel.to_path_buf()) } else { Resolved::Outside };
    }
    // Normalise: `..` may not climb above the asset's folder.
    let mut depth: usize = 0;
    let mut escapes = false;
    for comp in decoded.split(['/', '\\']) {
        match comp {
            "" | "." => {}
            ".." => {
                if depth == 0 {
                    escapes = true;
                } else {
                    depth -= 1;
                }
            }
            _ => depth += 1,
        }
    }
    if escapes && !allow_outside {
        return Resolved::Outside;
    }
    // Lexical normalisation: "textures/../x.png" must not need a "textures" folder.
    let mut parts: Vec<&std::ffi::OsStr> = Vec::new();
    let mut ups = 0usize;
    for comp in Path::new(&decoded).components() {
        match comp {
            Component::Normal(c) => parts.push(c),
            Component::ParentDir if parts.pop().is_none() => ups += 1,
            _ => {}
        }
    }
    let mut out = base_dir.to_path_buf();
    for _ in 0..ups {
        out.push("..");
    }
    for p in parts {
        out.push(p);
    }
    Resolved::File(out)
}
