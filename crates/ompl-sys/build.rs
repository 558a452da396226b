//! Builds the C++ shim against Debian's OMPL 1.5.
//!
//! Debian's `ompl.pc` prints a broken `-L_link_dirs-NOTFOUND`, so pkg-config is not used: the
//! headers are taken from /usr/include/ompl-1.5 and /usr/include/eigen3, and `ompl`,
//! `boost_serialization`, `boost_filesystem` and `boost_system` are linked explicitly.
use std::path::Path;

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
    cxx_build::bridge("src/lib.rs")
        .file("cpp/shim.cc")
        .include(&ompl)
        .include(&eigen)
        .include("cpp")
        .flag_if_supported("-std=c++17")
        .flag_if_supported("-w")
        .opt_level(2)
        .compile("primgrasp_ompl_shim");
    if let Ok(dir) = std::env::var("OMPL_LIB_DIR") {
        println!("cargo:rustc-link-search=native={dir}");
    }
    for lib in [
        "ompl",
        "boost_serialization",
        "boost_filesystem",
        "boost_system",
    ] {
        println!("cargo:rustc-link-lib={lib}");
    }
    println!("cargo:rerun-if-changed=cpp/shim.cc");
    println!("cargo:rerun-if-changed=cpp/shim.h");
    println!("cargo:rerun-if-changed=src/lib.rs");
    println!("cargo:rerun-if-env-changed=OMPL_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=OMPL_LIB_DIR");
}
