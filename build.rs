//! Root build script: records where the project's `models/` directory is, so that the library
//! finds its MJCF files from any working directory (`apprentice::models::dir`), and adds the
//! rpath to the MuJoCo 4 library when the `mujoco4` engine is selected.
fn main() {
    let manifest = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    println!("cargo:rustc-env=APPRENTICE_MODELS_DIR={manifest}/models");
    println!("cargo:rerun-if-changed=build.rs");
    // With the `mujoco4` engine the library lives in a cache directory: give this package's
    // binaries, tests and examples an rpath to it (mujoco-sys reports it as `lib_dir`).
    if std::env::var_os("CARGO_FEATURE_MUJOCO4").is_some()
        && let Ok(dir) = std::env::var("DEP_MUJOCO_LIB_DIR")
    {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
