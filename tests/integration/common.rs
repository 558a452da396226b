//! Shared helpers.
use std::path::PathBuf;

/// `../shared` beside the checkout (or `$PRIMGRASP_SHARED`), if it exists.
pub fn shared_dir() -> Option<PathBuf> {
    let p = std::env::var_os("PRIMGRASP_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    p.join("data/clouds").is_dir().then_some(p)
}

/// A real cloud from `../shared/data/clouds`, or `None` after printing why the test skips.
pub fn shared_cloud(name: &str) -> Option<PathBuf> {
    match shared_dir() {
        Some(d) => Some(d.join("data/clouds").join(name)),
        None => {
            eprintln!("SKIP: ../shared/data/clouds is absent, so the real-cloud check on {name} does not run");
            None
        }
    }
}

/// A fresh temporary folder under the target directory.
pub fn temp_dir(name: &str) -> PathBuf {
    let d =
        PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// The `primgrasp` binary.
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_primgrasp"))
}
