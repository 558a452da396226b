//! Pictures: `--viz` PNGs (size, known-grasp pixels, determinism), `--html` in headless
//! Chromium, `render` over every scene file, and bad picture options.
use crate::common::{bin, pose_arg, run_ok, synth, temp_dir};
use primgrasp_viz::palette;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn decode(p: &Path) -> image::RgbImage {
    image::open(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .to_rgb8()
}

fn count(img: &image::RgbImage, c: [u8; 3]) -> usize {
    img.pixels().filter(|p| p.0 == c).count()
}

/// Every detected grasp's glyph lands on pixels of its kind's colour: the palm's quarter
/// points, in the oblique or the top view (a label may cover one view, never both).
#[test]
fn known_grasps_project_onto_pixels_of_their_colour() {
    let gripper = primgrasp_grasp::Gripper::MICO;
    for name in ["primitives", "default"] {
        let scan = primgrasp_synth::render(&primgrasp_synth::SceneSpec::builtin(name).unwrap(), 1)
            .unwrap();
        let (scene, det, _) = primgrasp::pipeline::detect_scan(&scan, &gripper).unwrap();
        let d = primgrasp::pictures::detect_drawing(name, &scan.cloud, &scene, &det, &gripper);
        let (canvas, layout) = primgrasp_viz::render(&d, 640, 480).unwrap();
        let png = primgrasp_viz::png_bytes(&canvas, Path::new("t.png")).unwrap();
        let img = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!((img.width(), img.height()), (640, 480));
        let mut grasps = 0;
        for (s, g) in det
            .iter()
            .flatten()
            .flat_map(|(_, g)| g.iter().map(move |g| (g.kind, g)))
        {
            grasps += 1;
            let want = palette::grasp(s);
            let (a, b) = primgrasp_viz::drawing::grasp_glyph(g, &gripper)[0];
            let hit = [0.25, 0.75].iter().any(|t| {
                let p = a + (b - a) * *t;
                layout.views.iter().any(|v| {
                    v.pixel(&p).is_some_and(|(x, y)| {
                        (x.saturating_sub(1)..=x + 1).any(|xx| {
                            (y.saturating_sub(1)..=y + 1).any(|yy| {
                                xx < 640
                                    && yy < 480
                                    && img.get_pixel(xx as u32, yy as u32).0 == want
                            })
                        })
                    })
                })
            });
            assert!(
                hit,
                "{name}: the {} grasp {} is not drawn in {want:?} where it projects",
                g.kind.name(),
                g.label
            );
        }
        assert!(grasps >= 3, "{name}: only {grasps} grasps");
        // The table is drawn in its colour, the objects in theirs.
        assert!(count(&img, palette::TABLE) > 5_000, "{name}: table pixels");
        for k in 0..scene.objects.len() {
            assert!(
                count(&img, palette::object(k)) > 50,
                "{name}: object {k} pixels"
            );
        }
    }
}

fn synth_scene(dir: &Path, scene: &str) -> (PathBuf, String) {
    let scene = root().join(scene);
    let (pcd, truth) = synth(dir, &[scene.to_str().expect("UTF-8 path")]);
    (pcd, pose_arg(&truth))
}

#[test]
fn viz_png_decodes_at_its_size_and_two_runs_give_identical_bytes() {
    let dir = temp_dir("viz-detect");
    let (pcd, pose) = synth_scene(&dir, "scenes/four_objects.toml");
    let mut bytes = Vec::new();
    for (cmd, name) in [
        ("detect", "a.png"),
        ("detect", "b.png"),
        ("segment", "s.png"),
    ] {
        let out = dir.join(name);
        run_ok(
            bin()
                .arg(cmd)
                .arg(&pcd)
                .arg("--camera-pose")
                .arg(&pose)
                .arg("--viz")
                .arg(&out)
                .args(["--viz-size", "640x480", "--quiet"]),
        );
        let img = decode(&out);
        assert_eq!((img.width(), img.height()), (640, 480), "{name}");
        assert!(count(&img, palette::TABLE) > 5_000, "{name}: table");
        bytes.push(std::fs::read(&out).unwrap());
    }
    assert_eq!(
        bytes[0], bytes[1],
        "two detect runs gave different PNG bytes"
    );
    // Segment draws no grasps; detect does.
    let seg = decode(&dir.join("s.png"));
    let det = decode(&dir.join("a.png"));
    let top = palette::grasp(primgrasp_grasp::GraspKind::Top);
    assert_eq!(count(&seg, top), 0);
    assert!(count(&det, top) > 20);
    // No temporary files are left beside the outputs.
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");
}

#[test]
fn feasible_viz_colours_each_grasp_by_its_verdict() {
    let dir = temp_dir("viz-feasible");
    let (pcd, pose) = synth_scene(&dir, "scenes/feasibility_reach.toml");
    let png = dir.join("f.png");
    let o = run_ok(
        bin()
            .arg("feasible")
            .arg(&pcd)
            .arg("--camera-pose")
            .arg(&pose)
            .arg("--json")
            .arg("--viz")
            .arg(&png)
            .args(["--viz-size", "800x600"]),
    );
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (mut ok, mut bad) = (0, 0);
    for obj in j["objects"].as_array().unwrap() {
        for g in obj["grasps"].as_array().into_iter().flatten() {
            if g["feasibility"]["verdict"] == "feasible" {
                ok += 1;
            } else {
                bad += 1;
            }
        }
    }
    assert!(
        ok > 0 && bad > 0,
        "the scene should have both verdicts: {ok} / {bad}"
    );
    let img = decode(&png);
    assert_eq!((img.width(), img.height()), (800, 600));
    assert!(
        count(&img, palette::FEASIBLE) > 20,
        "no feasible-green pixels"
    );
    assert!(
        count(&img, palette::REJECTED) > 20,
        "no rejected-red pixels"
    );
    // Grasp kinds' colours are not used after a verdict.
    assert_eq!(
        count(&img, palette::grasp(primgrasp_grasp::GraspKind::Side)),
        0
    );
}

#[test]
fn pick_viz_draws_robot_and_path_and_html_loads_in_headless_chromium() {
    let dir = temp_dir("viz-pick");
    let png = dir.join("pick.png");
    let html = dir.join("pick.html");
    run_ok(
        bin()
            .current_dir(root())
            .arg("pick")
            .arg("scenes/pick/sphere.toml")
            .arg("--viz")
            .arg(&png)
            .arg("--html")
            .arg(&html)
            .arg("--quiet"),
    );
    let img = decode(&png);
    assert_eq!((img.width(), img.height()), (1280, 720));
    assert!(count(&img, palette::PATH) > 30, "tool path");
    assert!(count(&img, palette::PICKED) > 10, "picked grasp");
    // The robot's shaded links: pixels of the grasp configuration's hue (blue dominant).
    let robot = img
        .pixels()
        .filter(|p| {
            let [r, g, b] = p.0.map(i32::from);
            b > r + 30 && b > g + 20 && r > 30
        })
        .count();
    assert!(robot > 2_000, "robot pixels: {robot}");
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(
        !page.contains("http://") && !page.contains("https://"),
        "the page must not fetch anything"
    );
    assert!(page.contains("\"anim\":{"), "no animation in the page");
    headless_chromium(&html, &dir);
}

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("PRIMGRASP_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.is_file())
}

fn chromium_cmd(exe: &Path, profile: &Path) -> std::process::Command {
    let mut c = std::process::Command::new(exe);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--enable-logging=stderr",
        "--v=0",
        "--virtual-time-budget=1500",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    c
}

fn headless_chromium(html: &Path, dir: &Path) {
    let Some(exe) = chromium() else {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("CI: chromium is missing (./x setup installs Debian's chromium)");
        }
        crate::common::record_skip(
            "no chromium (apt-get install chromium, or ./x setup): the HTML view is not loaded",
        );
        return;
    };
    let url = format!("file://{}", html.canonicalize().unwrap().display());
    // One start of the browser: the DOM after the scripts ran, and a screenshot.
    let shot = dir.join("shot.png");
    let o = chromium_cmd(&exe, &dir.join("profile"))
        .arg("--window-size=1000,700")
        .arg(format!("--screenshot={}", shot.display()))
        .arg("--dump-dom")
        .arg(&url)
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&o.stdout);
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    assert!(
        dom.contains("<body data-status=\"ok\">"),
        "the page did not draw: {}",
        dom.lines()
            .find(|l| l.contains("<body"))
            .unwrap_or("no <body>")
    );
    let console: Vec<&str> = log.lines().filter(|l| l.contains(":CONSOLE")).collect();
    assert!(console.is_empty(), "console output: {console:#?}");
    let img = decode(&shot);
    // Not blank: the background, the table's grey and the robot's blue are all there.
    let mut colours: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    colours.sort_unstable();
    colours.dedup();
    assert!(
        colours.len() > 200,
        "screenshot looks blank: {} colours",
        colours.len()
    );
    let non_bg = img.pixels().filter(|p| p.0 != [250, 250, 250]).count();
    assert!(
        non_bg > 50_000,
        "screenshot looks blank: {non_bg} drawn pixels"
    );
}

#[test]
fn render_draws_every_scene_file() {
    let dir = temp_dir("viz-render");
    // The synthetic scenes and the clutter scenes.
    let mut files: Vec<PathBuf> = ["scenes", "scenes/clutter"]
        .iter()
        .flat_map(|d| std::fs::read_dir(root().join(d)).unwrap().flatten())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    // And one pick scene (planning included; every pick scene is planned in pick.rs).
    files.push(root().join("scenes/pick/three_primitives.toml"));
    assert!(files.len() >= 8);
    for f in &files {
        let out = dir.join(format!("{}.png", f.file_stem().unwrap().to_string_lossy()));
        run_ok(
            bin()
                .current_dir(root())
                .arg("render")
                .arg(f)
                .arg("--viz")
                .arg(&out)
                .args(["--viz-size", "640x480", "--quiet"]),
        );
        let img = decode(&out);
        assert_eq!((img.width(), img.height()), (640, 480), "{}", f.display());
        assert!(
            count(&img, palette::TABLE) > 2_000,
            "{}: no table drawn",
            f.display()
        );
    }
}

#[test]
fn bad_picture_options_fail_clearly_and_write_nothing() {
    let dir = temp_dir("viz-bad");
    let scene = root().join("scenes/four_objects.toml");
    for (args, want) in [
        (vec!["--viz-size", "100x100"], "--viz-size 100x100"),
        (vec!["--viz-size", "640by480"], "expected WIDTHxHEIGHT"),
        (vec!["--viz-size", "640x4.5"], "not a whole number"),
    ] {
        let out = dir.join("x.png");
        let o = bin()
            .arg("render")
            .arg(&scene)
            .arg("--viz")
            .arg(&out)
            .args(&args)
            .output()
            .unwrap();
        assert!(!o.status.success());
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(want), "{args:?}: {e}");
        assert!(!out.exists());
    }
    let missing = dir.join("no/such/folder/x.png");
    let o = bin()
        .arg("render")
        .arg(&scene)
        .arg("--viz")
        .arg(&missing)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("does not exist") && e.contains("no/such/folder"),
        "{e}"
    );
    let o = bin()
        .arg("render")
        .arg(dir.join("nope.toml"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope.toml"));
}

/// Long work prints plain progress lines when stderr is not a terminal; `--quiet` silences
/// them, and stdout (the table) is the same either way.
#[test]
fn progress_lines_without_a_terminal_and_quiet_silences_them() {
    let run = |quiet: bool| {
        let mut c = bin();
        c.current_dir(root())
            .args(["bench", "render", "--runs", "1"]);
        if quiet {
            c.arg("--quiet");
        }
        let o = run_ok(&mut c);
        (
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let (out, err) = run(false);
    assert!(err.contains("bench render: 4/4 drawings"), "{err}");
    assert!(out.contains("| detect default |"), "{out}");
    let (out_q, err_q) = run(true);
    assert!(
        !err_q.contains("bench render:") && !err_q.contains("drawings"),
        "--quiet still printed progress: {err_q}"
    );
    // The same table either way: every line's first cell (the row names, the header and its
    // rule; the whole line where it has no cells), each number masked as one '#' (a timing can
    // gain a digit on a loaded machine): only the timings may differ.
    let cells = |s: &str| -> Vec<String> {
        s.lines()
            .map(|l| {
                let mut out = String::new();
                for c in l.split('|').nth(1).unwrap_or(l).trim().chars() {
                    if !c.is_ascii_digit() {
                        out.push(c);
                    } else if !out.ends_with('#') {
                        out.push('#');
                    }
                }
                out
            })
            .collect()
    };
    assert_eq!(cells(&out), cells(&out_q), "the table changed with --quiet");
    assert!(
        cells(&out_q).iter().any(|c| c == "detect default"),
        "{out_q}"
    );
}

/// A pick scene with a `[target]`: the target's grasps are red with their reason, the other
/// object's grey ("not the target"), none green.
#[test]
fn pick_picture_tells_untargeted_grasps_from_rejected_ones() {
    let dir = temp_dir("viz-target");
    let out = dir.join("oor.png");
    run_ok(
        bin()
            .current_dir(root())
            .args(["render", "scenes/pick/out_of_reach.toml", "--viz"])
            .arg(&out)
            .args(["--viz-size", "800x450", "--quiet"]),
    );
    let img = decode(&out);
    assert!(count(&img, palette::REJECTED) > 20, "rejected");
    assert!(count(&img, palette::NOT_TARGET) > 20, "not the target");
    assert_eq!(
        count(&img, palette::FEASIBLE),
        0,
        "nothing is feasible here"
    );
    assert_eq!(count(&img, palette::PICKED), 0, "nothing is picked here");
}
