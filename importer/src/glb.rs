//! The GLB container: our own check of it, done before the gltf crate sees the bytes (its
//! reader subtracts and slices with lengths taken from the file), and the one GLB writer
//! (the gltf crate's), for the sample generator and the tests.

/// The chunks of a structurally valid GLB.
pub(crate) struct GlbChunks<'a> {
    pub json: &'a [u8],
    pub bin: Option<&'a [u8]>,
}

const JSON: u32 = 0x4E4F_534A;
const BIN: u32 = 0x004E_4942;

fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// Splits a GLB, refusing every length that does not fit.
pub(crate) fn split(bytes: &[u8]) -> Result<GlbChunks<'_>, String> {
    if bytes.len() < 12 {
        return Err(format!("file is {} bytes, shorter than the 12-byte GLB header", bytes.len()));
    }
    let version = u32_at(bytes, 4).unwrap_or(0);
    if version != 2 {
        return Err(format!("GLB version {version}, only version 2 is supported"));
    }
    let length = u32_at(bytes, 8).unwrap_or(0) as usize;
    if length > bytes.len() {
        return Err(format!("header says the file is {length} bytes but it holds {}", bytes.len()));
    }
    if length < 20 {
        return Err(format!("header length {length} leaves no room for the JSON chunk"));
    }
    let body = &bytes[..length];
    let mut at = 12usize;
    let mut json = None;
    let mut bin = None;
    let mut chunk_index = 0usize;
    while at < body.len() {
        let (Some(chunk_len), Some(chunk_type)) = (u32_at(body, at), u32_at(body, at + 4)) else {
            return Err(format!("chunk {chunk_index} header at byte {at} is cut off (file length {length})"));
        };
        let start = at + 8;
        let end = start.checked_add(chunk_len as usize).filter(|&e| e <= body.len()).ok_or_else(|| {
            format!(
                "chunk {chunk_index} claims {chunk_len} bytes at {start}..{} but the file holds {length}",
                start as u64 + chunk_len as u64
            )
        })?;
        let data = &body[start..end];
        match (chunk_index, chunk_type) {
            (0, JSON) => json = Some(data),
            (0, other) => {
                return Err(format!("first chunk has type {:?}, expected JSON", String::from_utf8_lossy(&other.to_le_bytes())))
            }
            (1, BIN) => bin = Some(data),
            // Unknown chunks are skipped as the specification says; the gltf crate
            // accepts only JSON followed by BIN, so anything else is refused below.
            (_, other) => {
                return Err(format!(
                    "chunk {chunk_index} has type {:?}; only a JSON chunk and one BIN chunk are supported",
                    String::from_utf8_lossy(&other.to_le_bytes())
                ))
            }
        }
        at = end;
        chunk_index += 1;
        // Chunks are 4-byte aligned; tolerate a trailing remainder shorter than a header.
        if body.len() - at < 8 && at < body.len() {
            break;
        }
    }
    let json = json.ok_or_else(|| "no JSON chunk".to_string())?;
    Ok(GlbChunks { json, bin })
}

/// A GLB of a JSON chunk and a BIN chunk, written by `gltf::binary::Glb` (the JSON padded
/// with spaces and the BIN chunk with zeros, to multiples of four bytes).
pub fn write(json: &[u8], bin: &[u8]) -> Vec<u8> {
    let glb = gltf::binary::Glb {
        // The writer computes the header itself; this one is not read.
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: json.into(),
        bin: Some(bin.into()),
    };
    glb.to_vec().expect("writing into a Vec cannot fail")
}

#[cfg(test)]
mod tests {
    #[test]
    fn written_glbs_split_back_padded() {
        let glb = super::write(b"{\"a\":1}", &[1, 2, 3, 4, 5]);
        assert_eq!(&glb[..4], b"glTF");
        assert_eq!(u32::from_le_bytes(glb[8..12].try_into().unwrap()) as usize, glb.len());
        let chunks = super::split(&glb).unwrap();
        assert_eq!(chunks.json, b"{\"a\":1} ");
        assert_eq!(chunks.bin, Some(&[1, 2, 3, 4, 5, 0, 0, 0][..]));
    }
}
