//! Build script of `mujoco-sys`: finds the installed MuJoCo, refuses a version other than 2.2.x,
//! runs bindgen over its header (layout tests on) and compiles the error-trapping C shim.
//!
//! Environment variables:
//! - `MUJOCO_INCLUDE_DIR`: the directory that contains `mujoco/mujoco.h` (default `/usr/include`).
//! - `MUJOCO_LIB_DIR`: the directory that contains `libmujoco.so` (default
//!   `/usr/lib/x86_64-linux-gnu`, where Debian's `libmujoco-dev` puts it).

use std::env;
use std::path::{Path, PathBuf};

const INSTALL_HINT: &str = "install Debian's MuJoCo 2.2.2 and libclang: \
     `apt-get install -y libmujoco-dev libclang-dev` (or point MUJOCO_INCLUDE_DIR / MUJOCO_LIB_DIR \
     at another MuJoCo 2.2.x installation)";

fn fail(message: &str) -> ! {
    eprintln!("\nerror: mujoco-sys: {message}\n  hint: {INSTALL_HINT}\n");
    std::process::exit(1);
}

/// Reads `#define mjVERSION_HEADER N` from the header.
fn header_version(header: &Path) -> u32 {
    let text = std::fs::read_to_string(header)
        .unwrap_or_else(|e| fail(&format!("cannot read {}: {e}", header.display())));
    text.lines()
        .find_map(|line| {
            let rest = line.trim().strip_prefix("#define mjVERSION_HEADER")?;
            rest.trim().parse::<u32>().ok()
        })
        .unwrap_or_else(|| fail(&format!("no mjVERSION_HEADER in {}", header.display())))
}

fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=MUJOCO_LIB_DIR");
    println!("cargo:rerun-if-changed=shim/shim.c");
    println!("cargo:rerun-if-changed=shim/shim.h");
    println!("cargo:rerun-if-changed=wrapper.h");

    let include_dir = PathBuf::from(
        env::var("MUJOCO_INCLUDE_DIR").unwrap_or_else(|_| "/usr/include".to_string()),
    );
    let lib_dir = PathBuf::from(
        env::var("MUJOCO_LIB_DIR").unwrap_or_else(|_| "/usr/lib/x86_64-linux-gnu".to_string()),
    );
    let header = include_dir.join("mujoco").join("mujoco.h");
    if !header.is_file() {
        fail(&format!("MuJoCo header not found at {}", header.display()));
    }
    println!("cargo:rerun-if-changed={}", header.display());
    let version = header_version(&header);
    if !(220..230).contains(&version) {
        fail(&format!(
            "found MuJoCo header version {version} at {}, but this crate binds MuJoCo 2.2.x \
             (mjVERSION_HEADER 220..229)",
            header.display()
        ));
    }
    let has_lib = ["libmujoco.so", "libmujoco.a"]
        .iter()
        .any(|name| lib_dir.join(name).exists());
    if !has_lib {
        fail(&format!("libmujoco.so not found in {}", lib_dir.display()));
    }

    println!("cargo:rustc-link-search=native={}", lib_dir.display());
    println!("cargo:rustc-link-lib=dylib=mujoco");
    println!("cargo:include={}", include_dir.display());
    println!("cargo:version={version}");

    cc::Build::new()
        .file("shim/shim.c")
        .include(&include_dir)
        .include("shim")
        .flag_if_supported("-std=c11")
        .warnings(true)
        .extra_warnings(true)
        .compile("apprentice_mujoco_shim");

    let bindings = bindgen::Builder::default()
        .header("wrapper.h")
        .clang_arg(format!("-I{}", include_dir.display()))
        .clang_arg("-Ishim")
        .clang_arg("-fparse-all-comments")
        .clang_arg("-fretain-comments-from-system-headers")
        .allowlist_function("mj[a-z]?_.*")
        .allowlist_function("apx_.*")
        .allowlist_type("mj.*")
        .allowlist_var("mj.*")
        .allowlist_var("APX_.*")
        .blocklist_function("mjui_.*")
        .default_enum_style(bindgen::EnumVariation::Consts)
        .prepend_enum_name(false)
        .derive_default(false)
        .no_copy("mjModel_")
        .no_copy("mjData_")
        .no_copy("mjVFS_")
        .layout_tests(true)
        .size_t_is_usize(true)
        .merge_extern_blocks(true)
        .generate()
        .unwrap_or_else(|e| fail(&format!("bindgen failed on {}: {e}", header.display())));
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("bindings.rs");
    bindings
        .write_to_file(&out)
        .unwrap_or_else(|e| fail(&format!("cannot write {}: {e}", out.display())));
}
