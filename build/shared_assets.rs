// The one switch for tests that read the third-party assets beside the repository
// (`../shared/assets`, present in CI and in the project's workspace, absent in a plain
// clone). Included by the build script of every package with such tests: when the folder
// exists the package is compiled with the cfg `lacquer_shared_assets`, and those tests
// carry
//
//     #[cfg_attr(not(lacquer_shared_assets), ignore = "needs ../shared/assets (absent)")]
//
// so that without it `cargo test` lists them as ignored, with the reason, instead of
// failing or passing unchecked. What the tests read lives in `tests/data/` where it is
// small enough to vendor.

/// `relative`: the assets folder relative to the package's manifest.
fn detect_shared_assets(relative: &str) {
    println!("cargo::rustc-check-cfg=cfg(lacquer_shared_assets)");
    let manifest = std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let dir = std::path::Path::new(&manifest).join(relative);
    if dir.is_dir() {
        println!("cargo::rustc-cfg=lacquer_shared_assets");
        // Watched only while it exists: a path that is missing would make cargo rerun
        // this script, and rebuild the package, on every build. Without it (no
        // rerun-if line at all) cargo reruns the script when a file of the package
        // changes, which is when a folder that appeared meanwhile is noticed.
        println!("cargo::rerun-if-changed={}", dir.display());
        println!("cargo::rerun-if-changed=build.rs");
    }
}
