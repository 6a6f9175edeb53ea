//! The glTF structure rules that make an asset unreadable as glTF 2.0, in glTF-Validator's
//! codes and words: the asset's version, and a node hierarchy that is a forest (no loops,
//! one parent per node, scenes list roots). One implementation: the importer refuses an
//! asset they find an error in (so `render`, `compile` and `inspect` refuse it), and
//! `lacquer validate` reports them as issues (validator/src/gltf/structure.rs).

use lacquer_schema::codes::{self, Rule};

/// One broken rule: where (a JSON pointer) and what (glTF-Validator's message).
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    pub rule: &'static Rule,
    pub pointer: String,
    pub message: String,
}

/// "2.0" -> (2, 0).
fn parse_version(s: &str) -> Option<(u64, u64)> {
    let (major, minor) = s.split_once('.')?;
    let digits = |t: &str| !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit()) && (t == "0" || !t.starts_with('0'));
    if !digits(major) || !digits(minor) {
        return None;
    }
    Some((major.parse().ok()?, minor.parse().ok()?))
}

/// `asset.<key>` (`version` or `minVersion`) = `value`: major 2, minor 0.
pub fn version(key: &str, value: &str) -> Option<Finding> {
    let pointer = format!("/asset/{key}");
    let (rule, message) = match parse_version(value) {
        None => (&codes::VALUE_NOT_IN_RANGE, format!("Value '{value}' does not match the version pattern MAJOR.MINOR.")),
        Some((major, _)) if major != 2 => {
            (&codes::UNKNOWN_ASSET_MAJOR_VERSION, format!("Unknown glTF major asset version: {major}."))
        }
        Some((_, minor)) if minor > 0 => {
            (&codes::UNKNOWN_ASSET_MINOR_VERSION, format!("Unknown glTF minor asset version: {minor}."))
        }
        _ => return None,
    };
    Some(Finding { rule, pointer, message })
}

/// The node hierarchy: `children[n]` lists node n's children as written (indices out of
/// range are skipped: another rule reports them), `scene_nodes[s]` scene s's nodes. One
/// parent per node, no loops (an iterative walk: linear, no recursion, so a hostile
/// hierarchy neither hangs nor overflows the stack), scenes list root nodes only.
pub fn nodes(children: &[Vec<usize>], scene_nodes: &[Vec<usize>]) -> Vec<Finding> {
    let n = children.len();
    let mut out = Vec::new();
    let mut parent: Vec<Option<usize>> = vec![None; n];
    for (p, kids) in children.iter().enumerate() {
        for (k, &c) in kids.iter().enumerate().filter(|(_, &c)| c < n) {
            match parent[c] {
                None => parent[c] = Some(p),
                Some(first) if first != p => out.push(Finding {
                    rule: &codes::NODE_PARENT_OVERRIDE,
                    pointer: format!("/nodes/{p}/children/{k}"),
                    message: format!("Value overrides parent of node {c} (already a child of node {first})."),
                }),
                _ => {}
            }
        }
    }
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
                match state.get(child) {
                    Some(0) => {
                        state[child] = 1;
                        stack.push((child, 0));
                    }
                    Some(1) => {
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
        out.push(Finding {
            rule: &codes::NODE_LOOP,
            pointer: format!("/nodes/{i}"),
            message: "Node is a part of a node loop.".into(),
        });
    }
    for (s, roots) in scene_nodes.iter().enumerate() {
        for (k, &i) in roots.iter().enumerate() {
            if parent.get(i).is_some_and(Option::is_some) {
                out.push(Finding {
                    rule: &codes::SCENE_NON_ROOT_NODE,
                    pointer: format!("/scenes/{s}/nodes/{k}"),
                    message: format!("Node {i} is not a root node."),
                });
            }
        }
    }
    out
}

/// The findings of both rules on a parsed document.
pub(crate) fn check(doc: &gltf::Document) -> Vec<Finding> {
    let json = doc.as_json();
    let asset = &json.asset;
    let mut out: Vec<Finding> = [("version", Some(&asset.version)), ("minVersion", asset.min_version.as_ref())]
        .into_iter()
        .filter_map(|(key, v)| version(key, v?))
        .collect();
    let children: Vec<Vec<usize>> =
        json.nodes.iter().map(|n| n.children.iter().flatten().map(|c| c.value()).collect()).collect();
    let scenes: Vec<Vec<usize>> = json.scenes.iter().map(|s| s.nodes.iter().map(|c| c.value()).collect()).collect();
    out.extend(nodes(&children, &scenes));
    out
}
