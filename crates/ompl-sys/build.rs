//! Builds the C++ half against Debian's OMPL 1.5, in two parts (cpp/backend.h says why):
//! - the back end, cpp/backend.cc, everything that calls OMPL: a shared library
//!   (`$OUT_DIR/libprimgrasp_ompl.so`, linked to OMPL and Boost) that the crate embeds and loads
//!   at its first planner;
//! - the front, cpp/shim.cc with the cxx bridge: a static library in every binary, which needs
//!   no OMPL (only `dlopen`).
//!
//! Debian's `ompl.pc` prints a broken `-L_link_dirs-NOTFOUND`, so pkg-config is not used: the
//! headers are taken from /usr/include/ompl-1.5 and /usr/include/eigen3, and `ompl`,
//! `boost_serialization`, `boost_filesystem` and `boost_system` are linked explicitly.
use std::path::{Path, PathBuf};
use std::process::Command;

fn main() {
    let ompl = std::env::var("OMPL_INCLUDE_DIR").unwrap_or_else(|_| "/usr/include/ompl-1.5".into());
    let eigen = std::env::var("EIGEN_INCLUDE_DIR").unwrap_or_else(|_| "/usr/include/eigen3".into());
    if !Path::new(&ompl)
        .join("ompl/geometric/SimpleSetup.h")
        .is_file()
    {
        panic!(
            "OMPL 1.5 headers not found in {ompl}: install them with `sudo apt-get install libompl-dev` \
             (or run ./x setup), or set OMPL_INCLUDE_DIR"
        );
    }
    let Some(out) = std::env::var_os("OUT_DIR").map(PathBuf::from) else {
        panic!("OUT_DIR is not set: build this crate with cargo");
    };
    // The back end: the same compiler and flags as the front (cc's, from CXX and CXXFLAGS).
    let so = out.join("libprimgrasp_ompl.so");
    let compiler = cc::Build::new()
        .cpp(true)
        .opt_level(2)
        .pic(true)
        .get_compiler();
    let mut cmd: Command = compiler.to_command();
    cmd.args(["-std=c++17", "-w", "-shared", "-fvisibility=hidden"])
        .args(["-ffunction-sections", "-fdata-sections"])
        .arg("-I")
        .arg(&ompl)
        .arg("-I")
        .arg(&eigen)
        .arg("cpp/backend.cc")
        .arg("-o")
        .arg(&so)
        // Every symbol resolved now (a missing one fails the build, not the first plan); no
        // unused code or symbol table (the image is embedded in every binary).
        .args([
            "-Wl,-z,defs",
            "-Wl,--gc-sections",
            "-Wl,-s",
            "-Wl,-soname,libprimgrasp_ompl.so",
        ]);
    if let Ok(dir) = std::env::var("OMPL_LIB_DIR") {
        cmd.arg(format!("-L{dir}"));
    }
    cmd.args([
        "-lompl",
        "-lboost_serialization",
        "-lboost_filesystem",
        "-lboost_system",
    ]);
    let status = cmd
        .status()
        .unwrap_or_else(|e| panic!("running the C++ compiler for cpp/backend.cc: {e}"));
    assert!(
        status.success(),
        "compiling and linking cpp/backend.cc against OMPL failed ({status}): {cmd:?}"
    );
    cxx_build::bridge("src/lib.rs")
        .file("cpp/shim.cc")
        .include("cpp")
        .flag_if_supported("-std=c++17")
        .flag_if_supported("-w")
        .opt_level(2)
        .compile("primgrasp_ompl_shim");
    // dlopen: in libc since glibc 2.34, in libdl before (linked only where needed).
    println!("cargo:rustc-link-lib=dl");
    for f in [
        "cpp/shim.cc",
        "cpp/shim.h",
        "cpp/backend.cc",
        "cpp/backend.h",
        "src/lib.rs",
    ] {
        println!("cargo:rerun-if-changed={f}");
    }
    println!("cargo:rerun-if-env-changed=OMPL_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=OMPL_LIB_DIR");
    println!("cargo:rerun-if-env-changed=EIGEN_INCLUDE_DIR");
}
