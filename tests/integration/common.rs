//! Shared helpers.
use std::path::PathBuf;

/// `../shared` beside the checkout (or `$PRIMGRASP_SHARED`), if it exists.
pub fn shared_dir() -> Option<PathBuf> {
    let p = std::env::var_os("PRIMGRASP_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    p.join("data/clouds").is_dir().then_some(p)
}

/// Skips a test that needs `../shared`: says so on stderr, and fails it under `CI=true`, where
/// `../shared` must be present (CI has it beside the clone).
pub fn skip_without_shared(what: &str) {
    let msg = format!("../shared/data/clouds is absent, so {what} does not run");
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("CI=true requires ../shared (or $PRIMGRASP_SHARED): {msg}");
    }
    record_skip(&msg);
}

/// Says on stderr that a check does not run and why, and adds the reason to
/// `target/tmp/skipped-tests.txt`, which `./x test` counts in its last line.
pub fn record_skip(msg: &str) {
    use std::io::Write;
    eprintln!("SKIP: {msg}");
    let log = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("skipped-tests.txt");
    if let Ok(mut f) = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
    {
        let _ = writeln!(f, "{msg}");
    }
}

/// A real cloud from `../shared/data/clouds`, or `None` after saying why the test skips
/// ([`skip_without_shared`]: a failure under `CI=true`).
pub fn shared_cloud(name: &str) -> Option<PathBuf> {
    match shared_dir() {
        Some(d) => Some(d.join("data/clouds").join(name)),
        None => {
            skip_without_shared(&format!("the real-cloud check on {name}"));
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

/// Runs `cmd`, failing the test with its stderr unless it succeeds.
pub fn run_ok(cmd: &mut std::process::Command) -> std::process::Output {
    let out = cmd.output().expect("run primgrasp");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// [`run_ok`], then its stdout as JSON.
pub fn run_json(cmd: &mut std::process::Command) -> serde_json::Value {
    serde_json::from_slice(&run_ok(cmd).stdout).expect("stdout is JSON")
}

/// `primgrasp synth` into `dir` (scan.pcd, truth.json) with `extra` arguments (a scene file, or
/// `--builtin NAME`, a seed); returns the cloud's path and the ground truth.
pub fn synth(dir: &std::path::Path, extra: &[&str]) -> (PathBuf, serde_json::Value) {
    let pcd = dir.join("scan.pcd");
    let truth = dir.join("truth.json");
    run_ok(
        bin()
            .args(["synth", "--out"])
            .arg(&pcd)
            .arg("--truth")
            .arg(&truth)
            .args(extra),
    );
    let t = serde_json::from_slice(&std::fs::read(&truth).expect("truth.json")).expect("JSON");
    (pcd, t)
}

/// The ground truth's `base_from_camera` as a `--camera-pose` argument.
pub fn pose_arg(t: &serde_json::Value) -> String {
    t["base_from_camera"]
        .as_array()
        .expect("base_from_camera")
        .iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(",")
}
