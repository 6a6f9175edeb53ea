//! JSON Pointer -> place in the file, for SARIF regions and the human output: a small
//! scanner over JSON that serde_json has already accepted (so well-formed and at most
//! 128 levels deep), which walks only the path the pointer names and skips the rest.

use crate::report::Region;

/// Finds where JSON pointers of one document are in its file.
#[derive(Debug)]
pub struct Locator {
    json: Vec<u8>,
    /// Offset of the JSON in the file (20 for a GLB's JSON chunk).
    base: usize,
    /// Binary files get byte offsets, text files lines and columns.
    binary: bool,
}

impl Locator {
    pub fn new(json: &[u8], base: usize, binary: bool) -> Locator {
        Locator { json: json.to_vec(), base, binary }
    }

    /// The region of what `pointer` names (an object member's key, an array element's
    /// value), or of its nearest ancestor that exists.
    pub fn region(&self, pointer: &str) -> Region {
        self.region_of_offset(self.base + locate(&self.json, pointer))
    }

    pub fn region_of_offset(&self, offset: usize) -> Region {
        if self.binary {
            return Region { line: None, column: None, byte_offset: Some(offset as u64) };
        }
        let (line, column) = line_column(&self.json, offset.saturating_sub(self.base));
        Region { line: Some(line), column: Some(column), byte_offset: None }
    }
}

fn ws(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && matches!(b[i], b' ' | b'\t' | b'\n' | b'\r') {
        i += 1;
    }
    i
}

/// The end of the string starting at `i` (on its opening quote).
fn skip_string(b: &[u8], mut i: usize) -> usize {
    i += 1;
    while i < b.len() {
        match b[i] {
            b'\\' => i += 2,
            b'"' => return i + 1,
            _ => i += 1,
        }
    }
    b.len()
}

/// The end of the value starting at `i`.
fn skip_value(b: &[u8], i: usize) -> usize {
    let mut i = ws(b, i);
    match b.get(i) {
        Some(b'"') => skip_string(b, i),
        Some(b'{') | Some(b'[') => {
            let mut depth = 0usize;
            while i < b.len() {
                match b[i] {
                    b'"' => {
                        i = skip_string(b, i);
                        continue;
                    }
                    b'{' | b'[' => depth += 1,
                    b'}' | b']' => {
                        depth -= 1;
                        if depth == 0 {
                            return i + 1;
                        }
                    }
                    _ => {}
                }
                i += 1;
            }
            b.len()
        }
        _ => {
            while i < b.len() && !matches!(b[i], b',' | b'}' | b']' | b' ' | b'\t' | b'\n' | b'\r') {
                i += 1;
            }
            i
        }
    }
}

fn unescape_token(t: &str) -> String {
    t.replace("~1", "/").replace("~0", "~")
}

/// Byte offset (in `json`) of what `pointer` names, or of its nearest existing ancestor.
/// An object member is found at its key, as an editor shows it; an element at its value.
pub fn locate(json: &[u8], pointer: &str) -> usize {
    let mut at = ws(json, 0);
    let mut key = None;
    for token in pointer.split('/').skip(1) {
        let token = unescape_token(token);
        match json.get(at) {
            Some(b'{') => {
                let mut i = ws(json, at + 1);
                let mut found = None;
                while json.get(i) == Some(&b'"') {
                    let key_end = skip_string(json, i);
                    let name: Option<String> = serde_json::from_slice(&json[i..key_end]).ok();
                    let value = ws(json, ws(json, key_end) + 1);
                    if name.as_deref() == Some(token.as_str()) {
                        found = Some((i, value));
                        break;
                    }
                    i = ws(json, skip_value(json, value));
                    if json.get(i) == Some(&b',') {
                        i = ws(json, i + 1);
                    }
                }
                let Some((k, value)) = found else {
                    return key.unwrap_or(at);
                };
                key = Some(k);
                at = value;
            }
            Some(b'[') => {
                let Ok(n) = token.parse::<usize>() else {
                    return key.unwrap_or(at);
                };
                let mut i = ws(json, at + 1);
                for _ in 0..n {
                    if json.get(i) == Some(&b']') {
                        return key.unwrap_or(at);
                    }
                    i = ws(json, skip_value(json, i));
                    if json.get(i) != Some(&b',') {
                        return key.unwrap_or(at);
                    }
                    i = ws(json, i + 1);
                }
                if matches!(json.get(i), Some(b']') | None) {
                    return key.unwrap_or(at);
                }
                key = None;
                at = i;
            }
            _ => return key.unwrap_or(at),
        }
    }
    key.unwrap_or(at)
}

/// 1-based line and column (UTF-16 code units, SARIF's default) of a byte offset.
pub fn line_column(text: &[u8], offset: usize) -> (u32, u32) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.iter().filter(|&&c| c == b'\n').count() as u32 + 1;
    let line_start = before.iter().rposition(|&c| c == b'\n').map_or(0, |p| p + 1);
    let column = String::from_utf8_lossy(&before[line_start..]).encode_utf16().count() as u32 + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC: &str = "{\n  \"asset\": {\"version\": \"2.0\"},\n  \"nodes\": [\n    {\"name\": \"a\"},\n    {\"children\": [0, 1]}\n  ]\n}\n";

    fn lc(p: &str) -> (u32, u32) {
        line_column(DOC.as_bytes(), locate(DOC.as_bytes(), p))
    }

    #[test]
    fn pointers_find_keys_and_elements() {
        assert_eq!(lc(""), (1, 1));
        assert_eq!(lc("/asset"), (2, 3));
        assert_eq!(lc("/asset/version"), (2, 13));
        assert_eq!(lc("/nodes/0"), (4, 5));
        assert_eq!(lc("/nodes/1/children"), (5, 6));
        assert_eq!(lc("/nodes/1/children/1"), (5, 22));
    }

    #[test]
    fn missing_parts_fall_back_to_the_nearest_ancestor() {
        assert_eq!(lc("/nodes/7"), lc("/nodes"));
        assert_eq!(lc("/asset/minVersion"), lc("/asset"));
        assert_eq!(lc("/nope/x"), (1, 1));
    }

    #[test]
    fn binary_files_get_byte_offsets() {
        let l = Locator::new(DOC.as_bytes(), 20, true);
        assert_eq!(l.region("/asset").byte_offset, Some(20 + 4));
    }
}
