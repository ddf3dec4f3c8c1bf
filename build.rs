//! Root build script: records where the project's `models/` directory is, so that the library
//! finds its MJCF files from any working directory (`apprentice::models::dir`).
fn main() {
    let manifest = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    println!("cargo:rustc-env=APPRENTICE_MODELS_DIR={manifest}/models");
    println!("cargo:rerun-if-changed=build.rs");
}
