//! The module trees keep apart: `scene` imports none of the others, `interchange` and `raster`
//! never import each other, and `report` (which draws with its own charts) imports neither.

fn imports(tree: &str, other: &str) -> Vec<String> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("src")
        .join(tree);
    let mut found = Vec::new();
    let mut todo = vec![dir];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            if e.path().is_dir() {
                todo.push(e.path());
                continue;
            }
            let text = std::fs::read_to_string(e.path()).unwrap();
            if text.contains(&format!("crate::{other}")) {
                found.push(e.path().display().to_string());
            }
        }
    }
    found
}

#[test]
fn scene_interchange_and_raster_keep_apart() {
    for (tree, other) in [
        ("scene", "interchange"),
        ("scene", "raster"),
        ("scene", "report"),
        ("interchange", "raster"),
        ("raster", "interchange"),
        ("report", "interchange"),
        ("report", "raster"),
        ("interchange", "report"),
        ("raster", "report"),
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
