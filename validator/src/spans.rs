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

/// Where the prims of a `.usda` layer are defined: the byte offset of each prim's `def`,
/// `over` or `class` keyword, by its path in the layer (Sdf's spelling, variants included:
/// `/Root{look=red}Ball`), found by a small scanner over the text that follows the nesting
/// of braces (prim bodies, variant sets, variants) and skips strings, comments, asset paths,
/// path references, metadata and values. Iterative and stored as a tree of path components
/// (memory linear in the text), so any nesting depth is safe; text it cannot follow only
/// loses prims, never panics.
#[derive(Debug, Default)]
pub struct UsdaPrims {
    text: Vec<u8>,
    /// (parent node, component: a prim's name or `{set=variant}`) -> node; node 0 is the layer.
    children: std::collections::HashMap<(usize, String), usize>,
    /// Each node's `def` offset (None: the layer, a variant, or a prim only ancestors reach).
    offsets: Vec<Option<usize>>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Tok {
    Word(usize, usize),
    /// A quoted string: the bytes between the quotes (escapes kept).
    Str(usize, usize),
    Punct(u8),
    End,
}

struct Lexer<'a> {
    b: &'a [u8],
    i: usize,
}

impl Lexer<'_> {
    /// The next token and where it starts.
    fn next(&mut self) -> (Tok, usize) {
        let b = self.b;
        loop {
            while self.i < b.len() && b[self.i].is_ascii_whitespace() {
                self.i += 1;
            }
            let rest = &b[self.i..];
            if rest.starts_with(b"#") || rest.starts_with(b"//") {
                self.i += rest.iter().position(|&c| c == b'\n').unwrap_or(rest.len());
            } else if rest.starts_with(b"/*") {
                self.i += find(&rest[2..], b"*/").map_or(rest.len(), |p| p + 4);
            } else {
                break;
            }
        }
        let start = self.i;
        let Some(&c) = b.get(start) else { return (Tok::End, start) };
        let rest = &b[start..];
        let tok = if rest.starts_with(b"\"\"\"") || rest.starts_with(b"\'\'\'") {
            let end = find_unescaped(&rest[3..], &rest[..3]).map_or(b.len(), |p| start + 3 + p);
            self.i = (end + 3).min(b.len());
            Tok::Str(start + 3, end)
        } else if c == b'"' || c == b'\'' {
            let mut j = start + 1;
            while j < b.len() && b[j] != c && b[j] != b'\n' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            let end = j.min(b.len());
            self.i = (end + 1).min(b.len());
            Tok::Str(start + 1, end)
        } else if rest.starts_with(b"@@@") {
            self.i = find(&rest[3..], b"@@@").map_or(b.len(), |p| start + 6 + p);
            Tok::Word(start, self.i)
        } else if c == b'@' {
            self.i = rest[1..].iter().position(|&x| x == b'@').map_or(b.len(), |p| start + 2 + p);
            Tok::Word(start, self.i)
        } else if c == b'<' {
            self.i = rest.iter().position(|&x| x == b'>').map_or(b.len(), |p| start + p + 1);
            Tok::Word(start, self.i)
        } else if b"{}()[]=,;".contains(&c) {
            self.i += 1;
            Tok::Punct(c)
        } else {
            let mut j = start;
            while j < b.len() && !b[j].is_ascii_whitespace() && !b"{}()[]=,;\"'@<#".contains(&b[j]) {
                j += 1;
            }
            self.i = j.max(start + 1);
            Tok::Word(start, self.i)
        };
        (tok, start)
    }

    /// Skips a group whose opening bracket was just read: to its matching close, counting
    /// (), [] and {} alike.
    fn skip_group(&mut self) {
        let mut depth = 1usize;
        while depth > 0 {
            match self.next().0 {
                Tok::Punct(b'(' | b'[' | b'{') => depth += 1,
                Tok::Punct(b')' | b']' | b'}') => depth -= 1,
                Tok::End => return,
                _ => {}
            }
        }
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

fn find_unescaped(hay: &[u8], needle: &[u8]) -> Option<usize> {
    let mut j = 0;
    while j + needle.len() <= hay.len() {
        if hay[j] == b'\\' {
            j += 2;
        } else if &hay[j..j + needle.len()] == needle {
            return Some(j);
        } else {
            j += 1;
        }
    }
    None
}

/// A scope of the layer's text.
enum Scope {
    /// The layer itself or a prim's body (or a variant's): prims defined here are the node's children.
    Prims(usize),
    /// A `variantSet "name" = { ... }` of the prim node.
    VariantSet(usize, String),
}

/// The components of a prim path in Sdf's spelling (`/A{v=x}B.attr` -> A, {v=x}, B): a
/// property part ends it.
fn components(path: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let (b, mut i, mut start) = (path.as_bytes(), 0, 0);
    while i <= b.len() {
        match b.get(i) {
            Some(b'{') => {
                if i > start {
                    out.push(&path[start..i]);
                }
                let end = path[i..].find('}').map_or(path.len(), |j| i + j + 1);
                out.push(&path[i..end]);
                i = end;
                start = end;
                continue;
            }
            None | Some(b'/') | Some(b'.') => {
                if i > start {
                    out.push(&path[start..i]);
                }
                if b.get(i) != Some(&b'/') {
                    break;
                }
                start = i + 1;
            }
            _ => {}
        }
        i += 1;
    }
    out
}

impl UsdaPrims {
    /// Scans a `.usda` layer's text (anything else finds no prims).
    pub fn scan(text: &[u8]) -> UsdaPrims {
        let mut prims = UsdaPrims { text: Vec::new(), children: Default::default(), offsets: vec![None] };
        let mut lx = Lexer { b: text, i: 0 };
        let word = |s: usize, e: usize| &text[s..e];
        let mut scopes = vec![Scope::Prims(0)];
        loop {
            let (tok, start) = lx.next();
            let Some(scope) = scopes.last() else { break };
            match (scope, tok) {
                (_, Tok::End) => break,
                (_, Tok::Punct(b'}')) => {
                    scopes.pop();
                }
                (_, Tok::Punct(b'(' | b'[')) => lx.skip_group(),
                (&Scope::Prims(parent), Tok::Word(s, e)) if matches!(word(s, e), b"def" | b"over" | b"class") => {
                    // def [TypeName] "name" [( metadata )] { body }
                    let mut t = lx.next().0;
                    while let Tok::Word(..) = t {
                        t = lx.next().0;
                    }
                    let Tok::Str(ns, ne) = t else { continue };
                    let name = String::from_utf8_lossy(&text[ns..ne]).into_owned();
                    let mut t = lx.next().0;
                    if t == Tok::Punct(b'(') {
                        lx.skip_group();
                        t = lx.next().0;
                    }
                    if t == Tok::Punct(b'{') {
                        let node = prims.node(parent, name);
                        prims.offsets[node].get_or_insert(start);
                        scopes.push(Scope::Prims(node));
                    }
                }
                (&Scope::Prims(parent), Tok::Word(s, e)) if word(s, e) == b"variantSet" => {
                    let Tok::Str(ns, ne) = lx.next().0 else { continue };
                    let set = String::from_utf8_lossy(&text[ns..ne]).into_owned();
                    if lx.next().0 == Tok::Punct(b'=') && lx.next().0 == Tok::Punct(b'{') {
                        scopes.push(Scope::VariantSet(parent, set));
                    }
                }
                (Scope::VariantSet(prim, set), Tok::Str(ns, ne)) => {
                    let component = format!("{{{set}={}}}", String::from_utf8_lossy(&text[ns..ne]));
                    let prim = *prim;
                    let mut t = lx.next().0;
                    if t == Tok::Punct(b'(') {
                        lx.skip_group();
                        t = lx.next().0;
                    }
                    if t == Tok::Punct(b'{') {
                        let node = prims.node(prim, component);
                        scopes.push(Scope::Prims(node));
                    }
                }
                // A dictionary, time samples or anything else in braces: no prims inside.
                (_, Tok::Punct(b'{')) => lx.skip_group(),
                _ => {}
            }
        }
        prims.text = text.to_vec();
        prims
    }

    /// The child `component` of `parent`, made when new.
    fn node(&mut self, parent: usize, component: String) -> usize {
        let next = self.offsets.len();
        let node = *self.children.entry((parent, component)).or_insert(next);
        if node == next {
            self.offsets.push(None);
        }
        node
    }

    /// Reads and scans a layer file: only a regular `.usda` (or text `.usd`) file of at most
    /// `max_bytes`; a binary (usdc) layer, a package member or anything else gives None.
    pub fn read(layer: &str, max_bytes: u64) -> Option<UsdaPrims> {
        let path = std::path::Path::new(layer);
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        if !matches!(ext.as_str(), "usda" | "usd") {
            return None;
        }
        let meta = std::fs::metadata(path).ok()?;
        if !meta.is_file() || meta.len() > max_bytes {
            return None;
        }
        let text = std::fs::read(path).ok()?;
        text.starts_with(b"#usda").then(|| UsdaPrims::scan(&text))
    }

    /// The byte offset of the prim at `path` (a property path names its prim), else of its
    /// nearest ancestor defined in the layer.
    pub fn offset(&self, path: &str) -> Option<usize> {
        let (mut node, mut found) = (0, None);
        for c in components(path) {
            let Some(&child) = self.children.get(&(node, c.to_string())) else { break };
            node = child;
            found = self.offsets[node].or(found);
        }
        found
    }

    /// The 1-based line and column of the prim at `path` (or its nearest defined ancestor).
    pub fn region(&self, path: &str) -> Option<Region> {
        let (line, column) = line_column(&self.text, self.offset(path)?);
        Some(Region { line: Some(line), column: Some(column), byte_offset: None })
    }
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

    const USDA: &str = r#"#usda 1.0
(
    defaultPrim = "Root"
    customLayerData = { string note = "def Fake {" }
)

def Xform "Root" (
    variantSets = ["look"]
    customData = { dictionary d = { int x = 1 } }
)
{
    # def Mesh "Commented" {
    string s = "} def Mesh \"InString\" {"
    float t.timeSamples = { 1: 2, 3: 4 }
    rel material:binding = </Root/Mat{a=b}>
    def Mesh "Ball"
    {
        def GeomSubset "Part" { }
    }
    over "Ov" { class "Cl" {} }
    variantSet "look" = {
        "red" (doc = "{") {
            def Mesh "Red" {}
        }
        "bare" {
            over "Ball" { }
        }
    }
    /* def Mesh "Block" { */ string doc = """ def Mesh "Triple" { """
    def Scope "After" {}
}
"#;

    fn at(p: &UsdaPrims, path: &str) -> Option<(u32, u32)> {
        p.region(path).map(|r| (r.line.unwrap(), r.column.unwrap()))
    }

    #[test]
    fn usda_prims_are_found_by_their_nesting() {
        let p = UsdaPrims::scan(USDA.as_bytes());
        assert_eq!(at(&p, "/Root"), Some((7, 1)));
        assert_eq!(at(&p, "/Root/Ball"), Some((16, 5)));
        assert_eq!(at(&p, "/Root/Ball/Part"), Some((18, 9)));
        assert_eq!(at(&p, "/Root/Ov"), Some((20, 5)));
        assert_eq!(at(&p, "/Root/Ov/Cl"), Some((20, 17)));
        assert_eq!(at(&p, "/Root{look=red}Red"), Some((23, 13)));
        assert_eq!(at(&p, "/Root{look=bare}Ball"), Some((26, 13)));
        assert_eq!(at(&p, "/Root/After"), Some((30, 5)));
        // Nothing in comments, strings, metadata or values is a prim: 8 prims and 2 variants.
        assert_eq!(p.offsets.iter().filter(|o| o.is_some()).count(), 8);
        assert_eq!(p.offsets.len(), 1 + 8 + 2);
        for fake in ["/Fake", "/Root/Commented", "/Root/InString", "/Root/Block", "/Root/Triple"] {
            assert_eq!(at(&p, fake), at(&p, "/Root").filter(|_| fake.starts_with("/Root")), "{fake}");
        }
    }

    #[test]
    fn usda_properties_and_undefined_prims_fall_back_to_the_prim_or_an_ancestor() {
        let p = UsdaPrims::scan(USDA.as_bytes());
        assert_eq!(at(&p, "/Root/Ball.material:binding"), at(&p, "/Root/Ball"));
        assert_eq!(at(&p, "/Root/Ball/Missing/Deeper"), at(&p, "/Root/Ball"));
        assert_eq!(at(&p, "/Root{look=red}Red/Child"), at(&p, "/Root{look=red}Red"));
        assert_eq!(at(&p, "/Root{look=zzz}X"), at(&p, "/Root"));
        assert_eq!(at(&p, "/Nope"), None);
        assert_eq!(components("/A{v=x}B/C.attr:x"), ["A", "{v=x}", "B", "C"]);
        assert_eq!(components("/A.rel[/B.c]"), ["A"]);
        assert_eq!(components("/"), Vec::<&str>::new());
    }

    #[test]
    fn usda_scanner_survives_hostile_text() {
        let deep = "def X \"a\" {".repeat(200_000);
        let p = UsdaPrims::scan(deep.as_bytes());
        assert_eq!(p.region("/a/a/a").map(|r| (r.line, r.column)), Some((Some(1), Some(23))));
        assert_eq!(p.offsets.len(), 200_001);
        for text in ["def", "def \"", "def X \"a\" (", "variantSet \"v\" = { \"x\" (", "\"\"\"", "@@@", "/*", "<", "}}}}"] {
            let _ = UsdaPrims::scan(text.as_bytes());
        }
        let noise: Vec<u8> = (0..100_000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8).collect();
        let _ = UsdaPrims::scan(&noise);
    }
}
