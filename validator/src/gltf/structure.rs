//! Checks of the document's structure beyond the schema: the asset version, extensions
//! declared / required / used, and the node hierarchy.

use std::collections::{BTreeMap, BTreeSet};

use serde_json::{Map, Value};

use lacquer_schema::codes;

use super::schema::pointer_token;
use crate::report::{at, Issue};

pub const VERSION_CHECK: &str = "gltf.version";
pub const EXTENSIONS_CHECK: &str = "gltf.extensions";
pub const NODES_CHECK: &str = "gltf.nodes";

/// "2.0" -> (2, 0).
fn parse_version(s: &str) -> Option<(u64, u64)> {
    let (major, minor) = s.split_once('.')?;
    let digits = |t: &str| !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit()) && (t == "0" || !t.starts_with('0'));
    if !digits(major) || !digits(minor) {
        return None;
    }
    Some((major.parse().ok()?, minor.parse().ok()?))
}

/// asset.version (and minVersion): major 2, minor 0.
pub fn version(root: &Map<String, Value>, out: &mut Vec<Issue>) {
    let Some(asset) = root.get("asset").and_then(Value::as_object) else {
        return;
    };
    for key in ["version", "minVersion"] {
        let Some(s) = asset.get(key).and_then(Value::as_str) else {
            continue;
        };
        let p = format!("/asset/{key}");
        match parse_version(s) {
            None => out.push(at(
                &codes::VALUE_NOT_IN_RANGE,
                VERSION_CHECK,
                p,
                format!("Value '{s}' does not match the version pattern MAJOR.MINOR."),
            )),
            Some((major, _)) if major != 2 => out.push(at(
                &codes::UNKNOWN_ASSET_MAJOR_VERSION,
                VERSION_CHECK,
                p,
                format!("Unknown glTF major asset version: {major}."),
            )),
            Some((_, minor)) if minor > 0 => out.push(at(
                &codes::UNKNOWN_ASSET_MINOR_VERSION,
                VERSION_CHECK,
                p,
                format!("Unknown glTF minor asset version: {minor}."),
            )),
            _ => {}
        }
    }
}

/// Every `extensions` object in the document: (pointer to it, extension name).
fn extension_objects(v: &Value, pointer: &mut String, found: &mut Vec<(String, String)>) {
    match v {
        Value::Object(obj) => {
            for (k, child) in obj {
                let len = pointer.len();
                pointer.push('/');
                pointer.push_str(&pointer_token(k));
                if k == "extensions" {
                    if let Some(exts) = child.as_object() {
                        for name in exts.keys() {
                            found.push((format!("{pointer}/{}", pointer_token(name)), name.clone()));
                        }
                    }
                }
                // Extras are the application's; extension objects may nest others.
                if k != "extras" {
                    extension_objects(child, pointer, found);
                }
                pointer.truncate(len);
            }
        }
        Value::Array(items) => {
            for (i, child) in items.iter().enumerate() {
                let len = pointer.len();
                pointer.push('/');
                pointer.push_str(&i.to_string());
                extension_objects(child, pointer, found);
                pointer.truncate(len);
            }
        }
        _ => {}
    }
}

/// Extensions that cannot be optional (glTF-Validator's list): their data changes how
/// everything else is read.
const MUST_BE_REQUIRED: &[&str] = &["KHR_mesh_quantization"];

fn names(root: &Map<String, Value>, key: &str) -> Vec<(usize, String)> {
    root.get(key)
        .and_then(Value::as_array)
        .map(|a| a.iter().enumerate().filter_map(|(i, v)| Some((i, v.as_str()?.to_string()))).collect())
        .unwrap_or_default()
}

/// extensionsUsed / extensionsRequired against the extension objects, and against what
/// Lacquer's importer implements (`supported`).
pub fn extensions(root: &Map<String, Value>, supported: &[&str], out: &mut Vec<Issue>) {
    let used = names(root, "extensionsUsed");
    let required = names(root, "extensionsRequired");
    let used_set: BTreeSet<&str> = used.iter().map(|(_, n)| n.as_str()).collect();
    let required_set: BTreeSet<&str> = required.iter().map(|(_, n)| n.as_str()).collect();
    let mut objects = Vec::new();
    extension_objects(&Value::Object(root.clone()), &mut String::new(), &mut objects);
    let mut with_objects: BTreeMap<&str, usize> = BTreeMap::new();
    for (pointer, name) in &objects {
        *with_objects.entry(name.as_str()).or_default() += 1;
        if !used_set.contains(name.as_str()) {
            out.push(at(
                &codes::UNDECLARED_EXTENSION,
                EXTENSIONS_CHECK,
                pointer.clone(),
                format!("Extension {name} is not declared in extensionsUsed."),
            ));
        }
    }
    for (i, name) in &required {
        if !used_set.contains(name.as_str()) {
            out.push(at(
                &codes::UNUSED_EXTENSION_REQUIRED,
                EXTENSIONS_CHECK,
                format!("/extensionsRequired/{i}"),
                format!("Unused extension '{name}' cannot be required."),
            ));
        }
        if !supported.contains(&name.as_str()) {
            out.push(at(
                &codes::GLTF_EXT_REQUIRED_UNSUPPORTED,
                EXTENSIONS_CHECK,
                format!("/extensionsRequired/{i}"),
                format!("Extension '{name}' is required, and Lacquer's importer does not implement it: the asset cannot be imported."),
            ));
        }
    }
    for (i, name) in &used {
        if MUST_BE_REQUIRED.contains(&name.as_str()) && !required_set.contains(name.as_str()) {
            out.push(at(
                &codes::NON_REQUIRED_EXTENSION,
                EXTENSIONS_CHECK,
                format!("/extensionsUsed/{i}"),
                format!("Extension '{name}' cannot be optional."),
            ));
        }
        if !with_objects.contains_key(name.as_str()) {
            out.push(at(
                &codes::GLTF_EXT_DECLARED_UNUSED,
                EXTENSIONS_CHECK,
                format!("/extensionsUsed/{i}"),
                format!("Extension '{name}' is declared in extensionsUsed but no object in the asset uses it."),
            ));
        }
        if !supported.contains(&name.as_str()) && !required_set.contains(name.as_str()) {
            out.push(at(
                &codes::GLTF_EXT_UNSUPPORTED,
                EXTENSIONS_CHECK,
                format!("/extensionsUsed/{i}"),
                format!("Extension '{name}' is not implemented by Lacquer's importer; its data is ignored."),
            ));
        }
    }
}

/// Node hierarchy: one parent per node, no cycles, scenes list root nodes only.
pub fn nodes(root: &Map<String, Value>, out: &mut Vec<Issue>) {
    let Some(nodes) = root.get("nodes").and_then(Value::as_array) else {
        return;
    };
    let n = nodes.len();
    let children: Vec<Vec<usize>> = nodes
        .iter()
        .map(|node| {
            node.get("children")
                .and_then(Value::as_array)
                .map(|c| c.iter().filter_map(Value::as_u64).map(|i| i as usize).filter(|&i| i < n).collect())
                .unwrap_or_default()
        })
        .collect();
    let mut parent: Vec<Option<usize>> = vec![None; n];
    for (p, kids) in children.iter().enumerate() {
        for (k, &c) in kids.iter().enumerate() {
            match parent[c] {
                None => parent[c] = Some(p),
                Some(first) if first != p => out.push(at(
                    &codes::NODE_PARENT_OVERRIDE,
                    NODES_CHECK,
                    format!("/nodes/{p}/children/{k}"),
                    format!("Value overrides parent of node {c} (already a child of node {first})."),
                )),
                _ => {}
            }
        }
    }
    // Loops: an iterative depth-first walk over every `children` edge (linear, no
    // recursion, so a hostile hierarchy neither hangs nor overflows the stack).
    let mut state = vec![0u8; n]; // 0 unseen, 1 on the walk's path, 2 done
    let mut in_loop = vec![false; n];
    for start in 0..n {
        if state[start] != 0 {
            continue;
        }
        let mut stack: Vec<(usize, usize)> = vec![(start, 0)];
        state[start] = 1;
        while let Some(&mut (node, ref mut next)) = stack.last_mut() {
            if let Some(&child) = children[node].get(*next) {
                *next += 1;
                match state[child] {
                    0 => {
                        state[child] = 1;
                        stack.push((child, 0));
                    }
                    1 => {
                        let from = stack.iter().position(|&(x, _)| x == child).unwrap_or(0);
                        for &(x, _) in &stack[from..] {
                            in_loop[x] = true;
                        }
                    }
                    _ => {}
                }
            } else {
                state[node] = 2;
                stack.pop();
            }
        }
    }
    for (i, _) in in_loop.iter().enumerate().filter(|(_, l)| **l) {
        out.push(at(&codes::NODE_LOOP, NODES_CHECK, format!("/nodes/{i}"), "Node is a part of a node loop.".into()));
    }
    for (s, scene) in root.get("scenes").and_then(Value::as_array).into_iter().flatten().enumerate() {
        for (k, v) in scene.get("nodes").and_then(Value::as_array).into_iter().flatten().enumerate() {
            if let Some(i) = v.as_u64().map(|i| i as usize).filter(|&i| i < n) {
                if parent[i].is_some() {
                    out.push(at(
                        &codes::SCENE_NON_ROOT_NODE,
                        NODES_CHECK,
                        format!("/scenes/{s}/nodes/{k}"),
                        format!("Node {i} is not a root node."),
                    ));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn codes_of(f: impl Fn(&Map<String, Value>, &mut Vec<Issue>), doc: Value) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        f(doc.as_object().unwrap(), &mut out);
        out.into_iter().map(|i| (i.rule.code, i.pointer.unwrap())).collect()
    }

    #[test]
    fn versions() {
        assert_eq!(codes_of(version, json!({"asset": {"version": "2.0"}})), []);
        assert_eq!(
            codes_of(version, json!({"asset": {"version": "3.0"}})),
            [("UNKNOWN_ASSET_MAJOR_VERSION", "/asset/version".into())]
        );
        assert_eq!(
            codes_of(version, json!({"asset": {"version": "2.1"}})),
            [("UNKNOWN_ASSET_MINOR_VERSION", "/asset/version".into())]
        );
        assert_eq!(codes_of(version, json!({"asset": {"version": "2"}})), [("VALUE_NOT_IN_RANGE", "/asset/version".into())]);
    }

    #[test]
    fn extension_declarations() {
        let doc = json!({
            "extensionsUsed": ["KHR_materials_clearcoat", "KHR_materials_sheen", "EXT_foo"],
            "extensionsRequired": ["KHR_draco_mesh_compression"],
            "materials": [{"extensions": {"KHR_materials_clearcoat": {}, "KHR_materials_ior": {}}}]
        });
        let got =
            codes_of(|r, o| extensions(r, &["KHR_materials_clearcoat", "KHR_materials_sheen", "KHR_materials_ior"], o), doc);
        assert_eq!(
            got,
            [
                ("UNDECLARED_EXTENSION", "/materials/0/extensions/KHR_materials_ior".into()),
                ("UNUSED_EXTENSION_REQUIRED", "/extensionsRequired/0".into()),
                ("GLTF_EXT_REQUIRED_UNSUPPORTED", "/extensionsRequired/0".into()),
                ("GLTF_EXT_DECLARED_UNUSED", "/extensionsUsed/1".into()),
                ("GLTF_EXT_DECLARED_UNUSED", "/extensionsUsed/2".into()),
                ("GLTF_EXT_UNSUPPORTED", "/extensionsUsed/2".into()),
            ]
        );
    }

    #[test]
    fn loops_two_parents_and_non_root_scene_nodes() {
        let doc = json!({
            "nodes": [{"children": [1]}, {"children": [2]}, {"children": [1]}, {"children": [2]}, {}],
            "scenes": [{"nodes": [0, 4, 2]}]
        });
        let got = codes_of(nodes, doc);
        assert!(got.contains(&("NODE_PARENT_OVERRIDE", "/nodes/3/children/0".into())), "{got:?}");
        assert!(got.contains(&("NODE_LOOP", "/nodes/1".into())), "{got:?}");
        assert!(got.contains(&("NODE_LOOP", "/nodes/2".into())), "{got:?}");
        assert!(got.contains(&("SCENE_NON_ROOT_NODE", "/scenes/0/nodes/2".into())), "{got:?}");
        assert!(!got.iter().any(|(c, p)| *c == "NODE_LOOP" && (p == "/nodes/0" || p == "/nodes/4")), "{got:?}");
    }
}
