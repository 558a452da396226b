//! `eval segment` against ground truth: the synthetic scans' labels (which the renderer knows
//! exactly) and, with `../shared`, the mOSD learn split, whose primgrasp figures the PCL LCCP
//! anchor's README reports with the same matching rule, scored by its own scorer.

use crate::common::{bin, run_json, run_ok, shared_dir, skip_without_shared, temp_dir};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Renders every scene file of `scenes` into `dir` (seed 1) and returns `dir`.
fn render_all(scenes: &Path, dir: &Path) -> PathBuf {
    let mut files: Vec<PathBuf> = std::fs::read_dir(scenes)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(!files.is_empty());
    for f in &files {
        let out = dir.join(f.with_extension("pcd").file_name().unwrap());
        run_ok(
            bin()
                .arg("synth")
                .arg(f)
                .arg("--out")
                .arg(&out)
                .args(["--seed", "1", "--quiet"]),
        );
    }
    dir.to_path_buf()
}

fn row<'a>(j: &'a serde_json::Value, subset: &str) -> &'a serde_json::Value {
    j["summary"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["subset"] == subset)
        .unwrap_or_else(|| panic!("no {subset} row in {j}"))
}

#[test]
fn every_object_of_the_separated_synthetic_scenes_is_found_once() {
    let dir = render_all(&repo().join("scenes"), &temp_dir("evalseg-synth"));
    let j = run_json(
        bin()
            .args(["eval", "segment", "--json", "--subset", "synthetic"])
            .arg(&dir),
    );
    let r = row(&j, "synthetic");
    // 9 scene files, 21 objects (their [[objects]] entries), all apart from each other or
    // stacked where the stack split separates them.
    assert_eq!(r["scenes"], 9);
    assert_eq!(r["objects"], 21);
    assert_eq!(r["recall"], 1.0, "{r}");
    assert_eq!(r["precision"], 1.0, "{r}");
    assert_eq!(r["under_segmented"], 0);
    assert!(r["mean_iou"].as_f64().unwrap() > 0.9, "{r}");
}

/// The synthetic clutter objects `segment` does not separate (scene, object id = label ÷ 10,
/// why), seed 1. A regression guard: a new miss fails, a fixed one is reported so the entry goes.
/// Without the concave split (`--no-split-concave`) four more merge: the can against the box's
/// front, the can against the cereal box, the can against the flat box's stack and the biscuit
/// box against the cereal box; with depth alone (`--no-colour-creases`) one more: the tea box
/// beside the cereal box.
const CLUTTER_MISSES: &[(&str, u32, &str)] = &[(
    "can_against_box",
    5,
    "the lying can against the second box's side: one cluster with it",
)];

#[test]
fn synthetic_clutter_is_scored_and_its_known_merges_are_the_only_misses() {
    let dir = render_all(&repo().join("scenes/clutter"), &temp_dir("evalseg-clutter"));
    let j = run_json(
        bin()
            .args(["eval", "segment", "--json", "--subset", "clutter"])
            .arg(&dir),
    );
    let r = row(&j, "clutter");
    assert_eq!(r["objects"], 38, "{r}");
    let mut misses = Vec::new();
    for s in j["scenes"].as_array().unwrap() {
        let stem = Path::new(s["file"].as_str().unwrap())
            .file_stem()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        for o in s["objects"].as_array().unwrap() {
            if o["found"] == false {
                // Every clutter miss today is a merge with a touching neighbour.
                assert_eq!(o["under_segmented"], true, "{stem} {o}");
                misses.push((stem.clone(), o["id"].as_u64().unwrap() as u32));
            }
        }
    }
    for (scene, id, why) in CLUTTER_MISSES {
        if !misses.iter().any(|(s, i)| s == scene && i == id) {
            eprintln!("note: {scene} object {id} is now found; CLUTTER_MISSES lists it: {why}");
        }
    }
    let new: Vec<_> = misses
        .iter()
        .filter(|(s, i)| !CLUTTER_MISSES.iter().any(|(cs, ci, _)| cs == s && ci == i))
        .collect();
    assert!(new.is_empty(), "objects no longer found: {new:?}");
    // Precision stays 1: the merges are the only errors, no cluster is a fragment.
    assert_eq!(r["precision"], 1.0, "{r}");
}

/// Colour where the depth is ambiguous: the tea box's front stands 1.5 cm proud of the cereal
/// box's beside it, a crease too shallow for depth alone. In their own colours (the renderer's
/// palette: red and blue) the tea box is its own cluster; with depth alone, or both boxes one
/// colour, it merges with the cereal box.
#[test]
fn colour_separates_boxes_that_touch_nearly_flush() {
    let dir = temp_dir("evalseg-colour");
    let scene = std::fs::read_to_string(repo().join("scenes/clutter/touching_boxes.toml")).unwrap();
    let one_colour = dir.join("one_colour.toml");
    std::fs::write(
        &one_colour,
        scene.replace("kind = \"box\"\n", "kind = \"box\"\nrgb = [200, 40, 40]\n"),
    )
    .unwrap();
    let tea = |toml: &Path, extra: &[&str]| -> serde_json::Value {
        let cloud = dir.join(toml.with_extension("pcd").file_name().unwrap());
        run_ok(
            bin()
                .arg("synth")
                .arg(toml)
                .arg("--out")
                .arg(&cloud)
                .args(["--seed", "1", "--quiet"]),
        );
        let j = run_json(
            bin()
                .args(["eval", "segment", "--json", "--subset", "clutter"])
                .args(extra)
                .arg(&cloud),
        );
        // The scene's second object, the tea box: id 3.
        j["scenes"][0]["objects"]
            .as_array()
            .unwrap()
            .iter()
            .find(|o| o["id"] == 3)
            .unwrap()
            .clone()
    };
    let own = repo().join("scenes/clutter/touching_boxes.toml");
    let t = tea(&own, &[]);
    assert_eq!(t["found"], true, "{t}");
    assert!(t["best_iou"].as_f64().unwrap() > 0.8, "{t}");
    let t = tea(&own, &["--no-colour-creases"]);
    assert_eq!(
        (&t["found"], &t["under_segmented"]),
        (&false.into(), &true.into()),
        "{t}"
    );
    let t = tea(&one_colour, &[]);
    assert_eq!(
        (&t["found"], &t["under_segmented"]),
        (&false.into(), &true.into()),
        "{t}"
    );
}

/// The join's past-an-occluder rule needs level tops: a tennis ball (6.6 cm high) and a lying
/// box (5 cm) seen on either side of a cereal box are two objects, not one surface running on
/// behind it. A table of `eval soak` (seed 240, 2026-12-24) had them joined under a 1.5 cm top
/// tolerance (noise brought their tops within it), and the lifted ball swept the box; the
/// default's 1 cm keeps them apart.
#[test]
fn a_ball_and_a_lower_box_behind_one_box_are_not_joined() {
    let dir = temp_dir("evalseg-ball-box");
    let scene = dir.join("ball_box.toml");
    std::fs::write(
        &scene,
        r#"[camera]
position = [-0.3, 0.0, 0.672]
look_at = [0.45, 0.0, -0.078]

[table]
center = [0.45, 0.0]
size = [1.0, 1.4]
top_z = -0.078

[[objects]]
kind = "sphere"
position = [0.425, 0.268]
radius = 0.033

[[objects]]
kind = "box"
position = [0.424, -0.013]
size = [0.13, 0.09, 0.05]
yaw_deg = -45.0

[[objects]]
kind = "box"
position = [0.315, 0.089]
size = [0.19, 0.07, 0.27]
yaw_deg = 45.0
"#,
    )
    .unwrap();
    for seed in ["1", "2", "3"] {
        let cloud = dir.join(format!("ball_box_{seed}.pcd"));
        run_ok(
            bin()
                .arg("synth")
                .arg(&scene)
                .arg("--out")
                .arg(&cloud)
                .args(["--seed", seed, "--quiet"]),
        );
        let j = run_json(
            bin()
                .args(["eval", "segment", "--json", "--subset", "clutter"])
                .arg(&cloud),
        );
        let s = &j["scenes"][0];
        assert_eq!(
            (&s["clusters"], &s["matched_clusters"]),
            (&3.into(), &3.into()),
            "seed {seed}: {s}"
        );
        for o in s["objects"].as_array().unwrap() {
            assert_eq!(o["found"], true, "seed {seed}: {o}");
        }
    }
}

/// The objects `eval segment` scores on one clutter scene file rendered at noise seed 1, with
/// `extra` flags each: one list of per-object JSON records for each entry of `runs`.
fn scene_objects(scene: &str, runs: &[&[&str]]) -> Vec<Vec<serde_json::Value>> {
    let stem = Path::new(scene).file_stem().unwrap().to_string_lossy();
    let cloud = temp_dir(&format!("evalseg-{stem}")).join(format!("{stem}.pcd"));
    run_ok(
        bin()
            .arg("synth")
            .arg(repo().join("scenes/clutter").join(scene))
            .arg("--out")
            .arg(&cloud)
            .args(["--seed", "1", "--quiet"]),
    );
    runs.iter()
        .map(|extra| {
            let j = run_json(
                bin()
                    .args(["eval", "segment", "--json", "--subset", "clutter"])
                    .args(*extra)
                    .arg(&cloud),
            );
            j["scenes"][0]["objects"].as_array().unwrap().clone()
        })
        .collect()
}

/// The scored object with `id` (label ÷ 10; object k of a scene file has id k + 2).
fn by_id(v: &[serde_json::Value], id: u64) -> serde_json::Value {
    v.iter().find(|o| o["id"] == id).unwrap().clone()
}

/// An object seen in two pieces is one object (the renderer's labels, like mOSD's, count it
/// once): the long box behind a tall one and the lying can behind a bottle come out whole, one
/// cluster each, where without the join (`--no-join-parts`) each is two.
#[test]
fn objects_seen_in_two_pieces_are_one_cluster_each() {
    let [joined, apart] = <[_; 2]>::try_from(scene_objects(
        "seen_in_two_pieces.toml",
        &[&[], &["--no-join-parts"]],
    ))
    .unwrap();
    // The long box is 3, the lying can 5.
    assert_eq!(joined.len(), 6);
    for o in &joined {
        assert_eq!(o["found"], true, "{o}");
        assert_eq!(o["over_segmented"], false, "{o}");
    }
    for id in [3, 5] {
        assert!(by_id(&joined, id)["best_iou"].as_f64().unwrap() > 0.9);
        assert_eq!(by_id(&apart, id)["over_segmented"], true, "{id}: {apart:?}");
    }
}

/// Objects lying diagonally in the image behind taller ones (a rod behind a bottle, a long box
/// behind a tall box) are seen in two pieces that each image row or column crosses once; the
/// join's lines along the two parts find each one cluster, where along rows and columns only
/// (`--no-join-along`) each stays two. The two cans of one height standing diagonally behind a
/// third box, partly hidden, stay two objects either way.
#[test]
fn objects_lying_diagonally_behind_others_are_one_cluster_each() {
    let [joined, apart] = <[_; 2]>::try_from(scene_objects(
        "lying_diagonally_behind.toml",
        &[&[], &["--no-join-along"]],
    ))
    .unwrap();
    // The rod is 3, the long box 5, the cans 7 and 8.
    assert_eq!(joined.len(), 7);
    for o in &joined {
        assert_eq!(o["found"], true, "{o}");
        assert_eq!(o["over_segmented"], false, "{o}");
        assert_eq!(o["under_segmented"], false, "{o}");
    }
    for id in [3, 5] {
        assert!(by_id(&joined, id)["best_iou"].as_f64().unwrap() > 0.9);
        assert_eq!(by_id(&apart, id)["over_segmented"], true, "{id}: {apart:?}");
    }
    for id in [7, 8] {
        assert_eq!(by_id(&apart, id)["found"], true, "{id}: {apart:?}");
    }
}

/// `--against PROGRAM` scores another segmenter through `segment`'s process contract (the PCL
/// LCCP anchor's): `primgrasp` itself, so run, scores object for object as in-process; a
/// segmenter that returns nothing finds nothing.
#[test]
fn another_segmenter_is_scored_beside_ours_through_segments_contract() {
    let dir = render_all(&repo().join("scenes/clutter"), &temp_dir("evalseg-against"));
    let j = run_json(
        bin()
            .args([
                "eval",
                "segment",
                "--json",
                "--subset",
                "clutter",
                "--against",
            ])
            .arg(env!("CARGO_BIN_EXE_primgrasp"))
            .arg(&dir),
    );
    let ours = j["scenes"].as_array().unwrap();
    let theirs = j["against"]["scenes"].as_array().unwrap();
    assert_eq!(ours.len(), 7);
    assert_eq!(ours.len(), theirs.len());
    for (a, b) in ours.iter().zip(theirs) {
        assert_eq!(a["file"], b["file"]);
        for k in [
            "clusters",
            "matched_clusters",
            "under_segmented_clusters",
            "objects",
        ] {
            assert_eq!(a[k], b[k], "{k} of {}", a["file"]);
        }
    }
    let r = &j["against"]["summary"][0];
    assert_eq!(
        (r["objects"].as_u64(), r["found"].as_u64()),
        (Some(38), Some(37)),
        "{r}"
    );
    // A segmenter that finds no object: recall 0, and precision 1 of no clusters.
    let none = dir.join("none.sh");
    std::fs::write(&none, "#!/bin/sh\necho '{\"objects\": []}'\n").unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&none, std::fs::Permissions::from_mode(0o755)).unwrap();
    let j = run_json(
        bin()
            .args([
                "eval",
                "segment",
                "--json",
                "--subset",
                "clutter",
                "--against",
            ])
            .arg(&none)
            .arg(&dir),
    );
    let r = &j["against"]["summary"][0];
    assert_eq!(r["found"], 0, "{r}");
    assert_eq!(r["clusters"], 0, "{r}");
    assert_eq!(r["recall"], 0.0, "{r}");
}

#[test]
fn the_mosd_learn_split_scores_as_the_lccp_anchor_reports_for_primgrasp() {
    let Some(shared) = shared_dir() else {
        skip_without_shared("eval segment on the mOSD learn split");
        return;
    };
    let clouds = shared.join("data/clouds");
    let j = run_json(
        bin()
            .args(["eval", "segment", "--json"])
            .arg(clouds.join("mosd_learn"))
            .arg(clouds.join("learn10.pcd"))
            .arg(clouds.join("learn33.pcd"))
            .arg(clouds.join("learn44.pcd")),
    );
    // anchors/pcl_lccp/README.md, "Results on the whole mOSD learn split", reports primgrasp's
    // found objects and returned clusters per subset (same matching rule, its own scorer) from
    // before the concave split and the join: boxes 38 / 38, stacked 16 / 18, occluded 12 / 24,
    // cylindric 35 / 46. Today's figures (the README's table) are the guard: found may rise
    // and clusters fall, not the reverse.
    for (subset, objects, found, clusters) in [
        ("boxes", 38, 38, 38),
        ("stacked", 20, 20, 21),
        ("occluded", 16, 16, 16),
        ("cylindric", 38, 38, 38),
    ] {
        let r = row(&j, subset);
        assert_eq!(r["objects"], objects, "{subset}: {r}");
        assert!(r["found"].as_u64().unwrap() >= found, "{subset}: {r}");
        assert!(r["clusters"].as_u64().unwrap() <= clusters, "{subset}: {r}");
    }
    assert_eq!(row(&j, "all")["scenes"], 45);
}

#[test]
fn eval_segment_names_a_cloud_without_labels() {
    let dir = temp_dir("evalseg-bad");
    // A PCD without the label field: x y z only.
    std::fs::write(
        dir.join("plain.pcd"),
        "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 1\n",
    )
    .unwrap();
    let o = bin()
        .current_dir(&dir)
        .args(["eval", "segment", "plain.pcd"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        String::from_utf8_lossy(&o.stderr).trim_end(),
        "error: plain.pcd: no `label` field: eval segment needs per-point labels (mOSD's, or those `primgrasp synth` writes)"
    );
}
