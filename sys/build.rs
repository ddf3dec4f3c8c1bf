//! Build script of `mujoco-sys`: finds MuJoCo, refuses a version other than the engine the
//! features select, runs bindgen over its header (layout tests on) and compiles the
//! error-trapping C shim.
//!
//! Engines:
//! - default: MuJoCo 2.2.x as shipped by Debian (`libmujoco-dev`): header under `/usr/include`,
//!   library in `/usr/lib/x86_64-linux-gnu`;
//! - feature `mujoco4`: MuJoCo 4.0.x from the PyPI wheel, unpacked by `scripts/fetch-mujoco4`
//!   into `$APPRENTICE_MUJOCO4_DIR` (default `~/.cache/apprentice/mujoco-4.0.1`), linked with an
//!   rpath so that binaries run without `LD_LIBRARY_PATH`. Sets `cfg(mujoco4)`.
//!
//! Environment variables (both engines):
//! - `MUJOCO_INCLUDE_DIR`: the directory that contains `mujoco/mujoco.h`;
//! - `MUJOCO_LIB_DIR`: the directory that contains `libmujoco.so`.

use std::env;
use std::path::{Path, PathBuf};

const INSTALL_HINT: &str = "install Debian's MuJoCo 2.2.2 and libclang: \
     `apt-get install -y libmujoco-dev libclang-dev` (or point MUJOCO_INCLUDE_DIR / MUJOCO_LIB_DIR \
     at another MuJoCo 2.2.x installation)";

const INSTALL_HINT_4: &str = "fetch MuJoCo 4.0.1 with `scripts/fetch-mujoco4` (and \
     `apt-get install -y libclang-dev` for bindgen), or point MUJOCO_INCLUDE_DIR / MUJOCO_LIB_DIR \
     at a MuJoCo 4.0.x installation";

fn engine4() -> bool {
    env::var_os("CARGO_FEATURE_MUJOCO4").is_some()
}

fn fail(message: &str) -> ! {
    let hint = if engine4() {
        INSTALL_HINT_4
    } else {
        INSTALL_HINT
    };
    eprintln!("\nerror: mujoco-sys: {message}\n  hint: {hint}\n");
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
    println!("cargo:rerun-if-env-changed=APPRENTICE_MUJOCO4_DIR");
    println!("cargo::rustc-check-cfg=cfg(mujoco4)");

    let engine4 = engine4();
    let (default_include, default_lib) = if engine4 {
        let root = env::var_os("APPRENTICE_MUJOCO4_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| {
                PathBuf::from(env::var_os("HOME").unwrap_or_default())
                    .join(".cache/apprentice/mujoco-4.0.1")
            });
        (root.join("include"), root.join("lib"))
    } else {
        (
            PathBuf::from("/usr/include"),
            PathBuf::from("/usr/lib/x86_64-linux-gnu"),
        )
    };
    let include_dir = env::var_os("MUJOCO_INCLUDE_DIR")
        .map(PathBuf::from)
        .unwrap_or(default_include);
    let lib_dir = env::var_os("MUJOCO_LIB_DIR")
        .map(PathBuf::from)
        .unwrap_or(default_lib);
    let header = include_dir.join("mujoco").join("mujoco.h");
    if !header.is_file() {
        fail(&format!("MuJoCo header not found at {}", header.display()));
    }
    println!("cargo:rerun-if-changed={}", header.display());
    let version = header_version(&header);
    let (wanted, range) = if engine4 {
        ("4.0.x (feature mujoco4)", 4_000_000..4_001_000)
    } else {
        ("2.2.x (the default engine)", 220..230)
    };
    if !range.contains(&version) {
        fail(&format!(
            "found MuJoCo header version {version} at {}, but this build binds MuJoCo {wanted}",
            header.display()
        ));
    }
    if engine4 {
        println!("cargo:rustc-cfg=mujoco4");
        // Binaries find the wheel's library without LD_LIBRARY_PATH (the root build script
        // repeats this for the apprentice package's own binaries, via DEP_MUJOCO_LIB_DIR).
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib_dir.display());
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
    println!("cargo:lib_dir={}", lib_dir.display());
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
