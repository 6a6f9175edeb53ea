//! The GLB container: header, chunk lengths, alignment and types, with byte offsets
//! (glTF 2.0 §4.4; glTF-Validator's GLB_* codes). Unlike the importer's split, which
//! refuses, this reports every problem it can and recovers the chunks where it can.

use lacquer_schema::codes::{self, Rule};

use crate::report::Issue;

pub const CHECK: &str = "gltf.container";

const JSON: u32 = 0x4E4F_534A;
const BIN: u32 = 0x004E_4942;

/// The chunks found.
#[derive(Default)]
pub struct Chunks<'a> {
    pub json: Option<&'a [u8]>,
    pub bin: Option<&'a [u8]>,
}

fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

fn issue(out: &mut Vec<Issue>, rule: &'static Rule, offset: usize, message: String) {
    out.push(Issue { offset: Some(offset as u64), ..Issue::new(rule, CHECK, message) });
}

fn type_name(t: u32) -> String {
    let b = t.to_le_bytes();
    if b.iter().all(|c| c.is_ascii_graphic() || *c == 0) {
        format!("{:?}", String::from_utf8_lossy(&b).trim_end_matches('\0'))
    } else {
        format!("0x{t:08X}")
    }
}

/// Splits a GLB, reporting every container problem.
pub fn check<'a>(bytes: &'a [u8], out: &mut Vec<Issue>) -> Chunks<'a> {
    let mut chunks = Chunks::default();
    if bytes.len() < 12 {
        issue(
            out,
            &codes::GLB_UNEXPECTED_END_OF_HEADER,
            bytes.len(),
            format!("The file is {} bytes, shorter than the 12-byte GLB header.", bytes.len()),
        );
        return chunks;
    }
    let magic = u32_at(bytes, 0).unwrap_or(0);
    if &bytes[..4] != b"glTF" {
        issue(out, &codes::GLB_INVALID_MAGIC, 0, format!("Invalid GLB magic value ({}).", type_name(magic)));
        return chunks;
    }
    let version = u32_at(bytes, 4).unwrap_or(0);
    if version != 2 {
        issue(out, &codes::GLB_INVALID_VERSION, 4, format!("Invalid GLB version value {version}."));
        return chunks;
    }
    let declared = u32_at(bytes, 8).unwrap_or(0) as usize;
    if declared < 20 {
        issue(out, &codes::GLB_LENGTH_TOO_SMALL, 8, format!("Declared GLB length ({declared}) is too small."));
        return chunks;
    }
    if declared != bytes.len() {
        issue(
            out,
            &codes::GLB_LENGTH_MISMATCH,
            8,
            format!("Declared length ({declared}) does not match GLB length ({}).", bytes.len()),
        );
    }
    if bytes.len() > declared {
        issue(
            out,
            &codes::GLB_EXTRA_DATA,
            declared,
            format!("{} bytes after the declared end of the GLB.", bytes.len() - declared),
        );
    }
    // Read as far as both the declared length and the file go.
    let end = declared.min(bytes.len());
    let mut at = 12usize;
    let mut index = 0usize;
    let mut seen_bin = false;
    while at < end {
        if end - at < 8 {
            issue(
                out,
                &codes::GLB_UNEXPECTED_END_OF_CHUNK_HEADER,
                at,
                format!("Chunk {index}'s header at byte {at} is cut off by the end of the GLB ({end})."),
            );
            break;
        }
        let len = u32_at(bytes, at).unwrap_or(0) as usize;
        let kind = u32_at(bytes, at + 4).unwrap_or(0);
        if !len.is_multiple_of(4) {
            issue(
                out,
                &codes::GLB_CHUNK_LENGTH_UNALIGNED,
                at,
                format!("Length of {} chunk ({len}) is not aligned to 4-byte boundaries.", type_name(kind)),
            );
        }
        let start = at + 8;
        let data_end = start.saturating_add(len);
        if data_end > declared {
            issue(
                out,
                &codes::GLB_CHUNK_TOO_BIG,
                at,
                format!("Chunk ({}) length ({len}) does not fit total GLB length ({declared}).", type_name(kind)),
            );
        }
        if data_end > bytes.len() {
            issue(
                out,
                &codes::GLB_UNEXPECTED_END_OF_CHUNK_DATA,
                bytes.len(),
                format!("Chunk {} ends at byte {data_end}, past the end of the file ({}).", type_name(kind), bytes.len()),
            );
            break;
        }
        let data = &bytes[start..data_end];
        match kind {
            JSON if index == 0 => {
                if len == 0 {
                    issue(out, &codes::GLB_EMPTY_CHUNK, at, "Chunk (JSON) cannot have zero length.".into());
                }
                chunks.json = Some(data);
            }
            JSON => issue(out, &codes::GLB_DUPLICATE_CHUNK, at, "Chunk of type JSON has already been used.".into()),
            _ if index == 0 => {
                issue(
                    out,
                    &codes::GLB_UNEXPECTED_FIRST_CHUNK,
                    at,
                    format!("First chunk must be of JSON type. Found {} instead.", type_name(kind)),
                );
                // Read on, as glTF-Validator does: a second BIN chunk is then a duplicate.
                seen_bin |= kind == BIN;
            }
            BIN if seen_bin => issue(out, &codes::GLB_DUPLICATE_CHUNK, at, "Chunk of type BIN has already been used.".into()),
            BIN if index != 1 => {
                issue(out, &codes::GLB_UNEXPECTED_BIN_CHUNK, at, "BIN chunk must be the second chunk.".into())
            }
            BIN => {
                seen_bin = true;
                if len == 0 {
                    issue(out, &codes::GLB_EMPTY_BIN_CHUNK, at, "Empty BIN chunk should be omitted.".into());
                }
                chunks.bin = Some(data);
            }
            other => issue(out, &codes::GLB_UNKNOWN_CHUNK_TYPE, at, format!("Unknown GLB chunk type: {}.", type_name(other))),
        }
        at = data_end;
        index += 1;
    }
    chunks
}

#[cfg(test)]
mod tests {
    use super::*;

    fn glb(json: &[u8], bin: Option<&[u8]>, declared: Option<u32>) -> Vec<u8> {
        let mut b = b"glTF".to_vec();
        b.extend(2u32.to_le_bytes());
        b.extend([0; 4]);
        b.extend((json.len() as u32).to_le_bytes());
        b.extend(JSON.to_le_bytes());
        b.extend(json);
        if let Some(bin) = bin {
            b.extend((bin.len() as u32).to_le_bytes());
            b.extend(BIN.to_le_bytes());
            b.extend(bin);
        }
        let n = declared.unwrap_or(b.len() as u32);
        b[8..12].copy_from_slice(&n.to_le_bytes());
        b
    }

    fn codes_of(bytes: &[u8]) -> Vec<&'static str> {
        let mut out = Vec::new();
        check(bytes, &mut out);
        out.iter().map(|i| i.rule.code).collect()
    }

    #[test]
    fn a_valid_glb_has_no_issues_and_both_chunks() {
        let b = glb(b"{}  ", Some(&[1, 2, 3, 4]), None);
        let mut out = Vec::new();
        let c = check(&b, &mut out);
        assert!(out.is_empty(), "{out:?}");
        assert_eq!(c.json, Some(&b"{}  "[..]));
        assert_eq!(c.bin, Some(&[1u8, 2, 3, 4][..]));
    }

    #[test]
    fn broken_containers_get_gltf_validator_codes() {
        assert_eq!(codes_of(b"glTF\x02\0\0"), ["GLB_UNEXPECTED_END_OF_HEADER"]);
        assert_eq!(codes_of(&glb(b"{}  ", None, Some(100))), ["GLB_LENGTH_MISMATCH"]);
        assert_eq!(codes_of(&glb(b"{} ", None, None)), ["GLB_CHUNK_LENGTH_UNALIGNED"]);
        let mut v3 = glb(b"{}  ", None, None);
        v3[4] = 3;
        assert_eq!(codes_of(&v3), ["GLB_INVALID_VERSION"]);
        let mut lying = glb(b"{}  ", Some(&[0; 8]), None);
        let n = lying.len();
        lying[20 + 4..20 + 8].copy_from_slice(&1000u32.to_le_bytes());
        assert_eq!(codes_of(&lying), ["GLB_CHUNK_TOO_BIG", "GLB_UNEXPECTED_END_OF_CHUNK_DATA"], "{n}");
        let mut extra = glb(b"{}  ", None, None);
        extra.extend([0; 4]);
        let declared = (extra.len() - 4) as u32;
        extra[8..12].copy_from_slice(&declared.to_le_bytes());
        assert_eq!(codes_of(&extra), ["GLB_LENGTH_MISMATCH", "GLB_EXTRA_DATA"]);
    }
}
