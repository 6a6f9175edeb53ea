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

fn issues(
    findings: impl IntoIterator<Item = lacquer_importer::structure::Finding>,
    check: &'static str,
    out: &mut Vec<Issue>,
) {
    out.extend(findings.into_iter().map(|f| at(f.rule, check, f.pointer, f.message)));
}

/// asset.version (and minVersion): major 2, minor 0 (the importer's rule, which refuses
/// what it finds an error in).
pub fn version(root: &Map<String, Value>, out: &mut Vec<Issue>) {
    let Some(asset) = root.get("asset").and_then(Value::as_object) else {
        return;
    };
    let found = ["version", "minVersion"]
        .into_iter()
        .filter_map(|key| lacquer_importer::structure::version(key, asset.get(key).and_then(Value::as_str)?));
    issues(found, VERSION_CHECK, out);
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

/// Node hierarchy: one parent per node, no cycles, scenes list root nodes only (the
/// importer's rule, which refuses what it finds an error in).
pub fn nodes(root: &Map<String, Value>, out: &mut Vec<Issue>) {
    let Some(nodes) = root.get("nodes").and_then(Value::as_array) else {
        return;
    };
    let indices = |v: Option<&Value>| -> Vec<usize> {
        v.and_then(Value::as_array)
            .map(|c| c.iter().filter_map(Value::as_u64).map(|i| i as usize).collect())
            .unwrap_or_default()
    };
    let children: Vec<Vec<usize>> = nodes.iter().map(|node| indices(node.get("children"))).collect();
    let scenes: Vec<Vec<usize>> =
        root.get("scenes").and_then(Value::as_array).into_iter().flatten().map(|s| indices(s.get("nodes"))).collect();
    issues(lacquer_importer::structure::nodes(&children, &scenes), NODES_CHECK, out);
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
