//! The library example (examples/fit_session.rs) runs on the bundled sample.

#[path = "../examples/fit_session.rs"]
mod fit_session;

#[test]
fn the_library_example_fits_the_sample() {
    let session = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/sample/session.toml"
    );
    let lines = fit_session::summary(std::path::Path::new(session)).expect("the sample fits");
    assert!(lines[0].contains("frames fitted"), "{lines:?}");
    // Three bones with lengths a blackbird has (tens of millimetres), and a wingbeat.
    let mm: Vec<f64> = lines
        .iter()
        .filter(|l| l.ends_with(" mm"))
        .filter_map(|l| l.split_whitespace().nth(1)?.parse().ok())
        .collect();
    assert_eq!(mm.len(), 3, "{lines:?}");
    assert!(mm.iter().all(|&l| (10.0..60.0).contains(&l)), "{lines:?}");
    assert!(lines.iter().any(|l| l.contains("wingbeat")), "{lines:?}");
}
