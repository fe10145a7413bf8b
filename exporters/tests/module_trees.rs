//! The three module trees keep apart: `scene` imports neither `interchange` nor `raster`, and
//! those two never import each other (issue 12).

fn imports(tree: &str, other: &str) -> Vec<String> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("src")
        .join(tree);
    let mut found = Vec::new();
    for e in std::fs::read_dir(&dir).unwrap().flatten() {
        let text = std::fs::read_to_string(e.path()).unwrap();
        if text.contains(&format!("crate::{other}")) {
            found.push(e.path().display().to_string());
        }
    }
    found
}

#[test]
fn scene_interchange_and_raster_keep_apart() {
    for (tree, other) in [
        ("scene", "interchange"),
        ("scene", "raster"),
        ("interchange", "raster"),
        ("raster", "interchange"),
    ] {
        assert_eq!(
            imports(tree, other),
            Vec::<String>::new(),
            "{tree} imports {other}"
        );
    }
    // The check sees an import where there is one.
    assert!(!imports("interchange", "scene").is_empty());
}
