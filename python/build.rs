//! With the `mujoco4` engine the MuJoCo library lives in a cache directory: give the extension
//! module an rpath to it (mujoco-sys reports it as `lib_dir`), as the root build script does
//! for the binaries.
fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    if std::env::var_os("CARGO_FEATURE_MUJOCO4").is_some()
        && let Ok(dir) = std::env::var("DEP_MUJOCO_LIB_DIR")
    {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
