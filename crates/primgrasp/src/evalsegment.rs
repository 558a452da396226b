//! `primgrasp eval segment`: segmentation scored against per-point labels, per subset.
//!
//! The labels are mOSD's (and `primgrasp synth`'s, which follow them): a point whose label ÷ 10
//! is k ≥ 2 belongs to object k, so the disjoint parts of an occluded object (labels 40 and 41)
//! are one object; 0–9 are no label, the table and the background. Only finite points count.
//!
//! The matching rule is the one `../shared/anchors/pcl_lccp` reports with, so the two tables
//! compare: a labelled object is **found** when a cluster overlaps it with IoU ≥ 0.5 on point
//! indices, each cluster matching at most one object (pairs taken in order of IoU). Recall is
//! found objects over labelled objects; precision is matched clusters over returned clusters.
//! An object is **over-segmented** when two or more clusters each hold at least 10 % of its
//! points; a cluster is **under-segmented** when it holds at least half the points of each of
//! two or more objects.

use anyhow::{bail, Context, Result};
use primgrasp_cloud::Cloud;
use primgrasp_segment::SegmentParams;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A cluster matches an object from this IoU on.
pub const MATCH_IOU: f64 = 0.5;
/// A cluster holding this share of an object's points counts toward its over-segmentation.
pub const OVER_SHARE: f64 = 0.1;
/// A cluster holding this share of each of two objects' points is under-segmented.
pub const UNDER_SHARE: f64 = 0.5;

/// The labelled objects of a cloud: object id (label ÷ 10 ≥ 2) → its finite points' indices.
pub fn labelled_objects(cloud: &Cloud) -> Option<BTreeMap<u32, Vec<u32>>> {
    let labels = cloud.label.as_ref()?;
    let mut out: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
    for (i, (&l, p)) in labels.iter().zip(&cloud.points).enumerate() {
        if l / 10 >= 2 && primgrasp_cloud::is_finite(p) {
            out.entry(l / 10).or_default().push(i as u32);
        }
    }
    Some(out)
}

/// How one labelled object fared.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectScore {
    /// Its id (label ÷ 10).
    pub id: u32,
    /// Its finite points.
    pub points: usize,
    /// The IoU of its match, or of its best-overlapping cluster when unmatched.
    pub best_iou: f64,
    /// Whether a cluster matched it (IoU ≥ [`MATCH_IOU`], one-to-one).
    pub found: bool,
    /// Whether two or more clusters each hold ≥ [`OVER_SHARE`] of it.
    pub over_segmented: bool,
    /// Whether a cluster holding half of it also holds half of another object.
    pub under_segmented: bool,
}

/// One scene's score.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneScore {
    /// The cloud file.
    pub file: String,
    /// Its subset.
    pub subset: String,
    /// Clusters returned.
    pub clusters: usize,
    /// Clusters matched to an object.
    pub matched_clusters: usize,
    /// Clusters holding half of each of two or more objects.
    pub under_segmented_clusters: usize,
    /// Every labelled object.
    pub objects: Vec<ObjectScore>,
    /// Time of `segment` on this cloud (loading excluded), ms.
    pub segment_ms: f64,
}

/// Scores `clusters` (point indices of the cloud) against the labelled `truth`.
pub fn score(
    truth: &BTreeMap<u32, Vec<u32>>,
    clusters: &[Vec<u32>],
) -> (Vec<ObjectScore>, usize, usize) {
    let owner: std::collections::HashMap<u32, u32> = truth
        .iter()
        .flat_map(|(&k, pts)| pts.iter().map(move |&i| (i, k)))
        .collect();
    // inter[(object, cluster)] = shared points.
    let mut inter: BTreeMap<(u32, usize), usize> = BTreeMap::new();
    for (c, pts) in clusters.iter().enumerate() {
        for i in pts {
            if let Some(&k) = owner.get(i) {
                *inter.entry((k, c)).or_default() += 1;
            }
        }
    }
    let iou =
        |k: u32, c: usize, n: usize| n as f64 / (truth[&k].len() + clusters[c].len() - n) as f64;
    let mut pairs: Vec<(f64, u32, usize)> = inter
        .iter()
        .map(|(&(k, c), &n)| (iou(k, c, n), k, c))
        .collect();
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut object_match: BTreeMap<u32, f64> = BTreeMap::new();
    let mut cluster_taken = vec![false; clusters.len()];
    for &(v, k, c) in &pairs {
        if v >= MATCH_IOU && !cluster_taken[c] && !object_match.contains_key(&k) {
            cluster_taken[c] = true;
            object_match.insert(k, v);
        }
    }
    // Clusters holding half of each of two or more objects.
    let mut halves: BTreeMap<usize, Vec<u32>> = BTreeMap::new();
    for (&(k, c), &n) in &inter {
        if n as f64 >= UNDER_SHARE * truth[&k].len() as f64 {
            halves.entry(c).or_default().push(k);
        }
    }
    let under_clusters: Vec<usize> = halves
        .iter()
        .filter(|(_, ks)| ks.len() >= 2)
        .map(|(&c, _)| c)
        .collect();
    let objects = truth
        .iter()
        .map(|(&k, pts)| {
            let shares = inter
                .iter()
                .filter(|(&(o, _), &n)| o == k && n as f64 >= OVER_SHARE * pts.len() as f64)
                .count();
            let best = pairs.iter().find(|p| p.1 == k).map_or(0.0, |p| p.0);
            ObjectScore {
                id: k,
                points: pts.len(),
                best_iou: object_match.get(&k).copied().unwrap_or(best),
                found: object_match.contains_key(&k),
                over_segmented: shares >= 2,
                under_segmented: under_clusters.iter().any(|c| halves[c].contains(&k)),
            }
        })
        .collect();
    let matched = cluster_taken.iter().filter(|&&t| t).count();
    (objects, matched, under_clusters.len())
}

/// The subset of an mOSD file from its name, as the dataset's README gives them: learn 0–16 /
/// test 0–15 boxes, learn 17–24 / test 16–23 stacked boxes, learn 25–32 / test 24–30 occluded,
/// learn 33–44 / test 31–42 cylindric, test 43–54 mixed, test 55–65 complex.
pub fn mosd_subset(path: &Path) -> Option<&'static str> {
    let stem = path.file_stem()?.to_str()?;
    let (split, n) = if let Some(n) = stem.strip_prefix("learn") {
        ("learn", n)
    } else {
        ("test", stem.strip_prefix("test")?)
    };
    let n: u32 = n.parse().ok()?;
    let ranges: &[(u32, &str)] = if split == "learn" {
        &[
            (16, "boxes"),
            (24, "stacked"),
            (32, "occluded"),
            (44, "cylindric"),
        ]
    } else {
        &[
            (15, "boxes"),
            (23, "stacked"),
            (30, "occluded"),
            (42, "cylindric"),
            (54, "mixed"),
            (65, "complex"),
        ]
    };
    ranges.iter().find(|(hi, _)| n <= *hi).map(|(_, s)| *s)
}

/// The cloud files named: each file as given, each folder's `.pcd` files in name order.
pub fn cloud_files(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("{}: cannot list the folder", p.display()))?
                .flatten()
                .map(|e| e.path())
                .filter(|f| f.extension().is_some_and(|e| e == "pcd"))
                .collect();
            if v.is_empty() {
                bail!("{}: the folder holds no .pcd file", p.display());
            }
            v.sort_by_key(|f| natural_key(f));
            out.extend(v);
        } else if p.exists() {
            out.push(p.clone());
        } else {
            bail!("{}: No such file or directory", p.display());
        }
    }
    if out.is_empty() {
        bail!("eval segment needs at least one labelled cloud or folder of clouds");
    }
    Ok(out)
}

/// `learn2` before `learn10`.
fn natural_key(p: &Path) -> (String, u64, String) {
    let s = p
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let stem = p
        .file_stem()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let digits: String = stem
        .chars()
        .rev()
        .take_while(char::is_ascii_digit)
        .collect();
    let head = stem[..stem.len() - digits.len()].to_string();
    let n = digits
        .chars()
        .rev()
        .collect::<String>()
        .parse()
        .unwrap_or(0);
    (head, n, s)
}

/// Segments and scores every file (in parallel; the order is kept). `subset` names the subset
/// of files whose names are not mOSD's (default `other`); `params` are `segment`'s.
pub fn run(
    files: &[PathBuf],
    subset: Option<&str>,
    params: &SegmentParams,
) -> Result<Vec<SceneScore>> {
    files
        .par_iter()
        .map(|f| {
            let (cloud, truth) = labelled(f)?;
            let t = std::time::Instant::now();
            let scene = primgrasp_segment::segment(&cloud, None, params)
                .with_context(|| f.display().to_string())?;
            let segment_ms = t.elapsed().as_secs_f64() * 1e3;
            let clusters: Vec<Vec<u32>> = scene.objects.into_iter().map(|o| o.indices).collect();
            Ok(scene_score(f, subset, &truth, &clusters, segment_ms))
        })
        .collect()
}

/// A labelled cloud and its objects; an error naming the file when it has no labels.
fn labelled(f: &Path) -> Result<(Cloud, BTreeMap<u32, Vec<u32>>)> {
    let cloud = primgrasp_cloud::io::read_cloud(f).with_context(|| f.display().to_string())?;
    let truth = labelled_objects(&cloud).with_context(|| {
        format!(
            "{}: no `label` field: eval segment needs per-point labels (mOSD's, or those `primgrasp synth` writes)",
            f.display()
        )
    })?;
    Ok((cloud, truth))
}

fn scene_score(
    f: &Path,
    subset: Option<&str>,
    truth: &BTreeMap<u32, Vec<u32>>,
    clusters: &[Vec<u32>],
    segment_ms: f64,
) -> SceneScore {
    let (objects, matched_clusters, under) = score(truth, clusters);
    let subset = subset
        .map(str::to_string)
        .or_else(|| mosd_subset(f).map(str::to_string))
        .unwrap_or_else(|| "other".into());
    SceneScore {
        file: f.display().to_string(),
        subset,
        clusters: clusters.len(),
        matched_clusters,
        under_segmented_clusters: under,
        objects,
        segment_ms,
    }
}

/// Another segmenter, scored beside `segment` on the same clouds in the same run: any program
/// with `primgrasp segment`'s contract, `PROGRAM segment CLOUD --json --indices` printing one
/// JSON object whose `objects[].indices` are row-major positions in the cloud (as
/// `../shared/anchors/pcl_lccp` does). The clouds run one after another, one process each, so
/// its times are not shared with ours; `segment_ms` is the program's own `timings_ms.total`
/// when it reports one (loading excluded, as ours), else the process's wall time.
pub fn run_external(
    files: &[PathBuf],
    subset: Option<&str>,
    program: &Path,
) -> Result<Vec<SceneScore>> {
    let mut out = Vec::with_capacity(files.len());
    for f in files {
        let (cloud, truth) = labelled(f)?;
        let t = std::time::Instant::now();
        let run = std::process::Command::new(program)
            .arg("segment")
            .arg(f)
            .args(["--json", "--indices"])
            .stdin(std::process::Stdio::null())
            .output()
            .with_context(|| format!("--against {}: cannot run it", program.display()))?;
        let wall_ms = t.elapsed().as_secs_f64() * 1e3;
        if !run.status.success() {
            let last = crate::process::last_line(&run.stderr);
            bail!(
                "--against {} on {}: exited with {} ({})",
                program.display(),
                f.display(),
                run.status,
                if last.is_empty() { "no message" } else { &last }
            );
        }
        let (clusters, own_ms) = external_clusters(&run.stdout, cloud.points.len())
            .with_context(|| format!("--against {} on {}", program.display(), f.display()))?;
        out.push(scene_score(
            f,
            subset,
            &truth,
            &clusters,
            own_ms.unwrap_or(wall_ms),
        ));
    }
    Ok(out)
}

/// The clusters of a segmenter's JSON (the last non-empty line of its output) and its own
/// `timings_ms.total`, checked against the cloud's `n` points.
pub fn external_clusters(stdout: &[u8], n: usize) -> Result<(Vec<Vec<u32>>, Option<f64>)> {
    let line = crate::process::last_line(stdout);
    if line.is_empty() {
        bail!("printed nothing on stdout");
    }
    let j: serde_json::Value =
        serde_json::from_str(&line).context("its output is not one JSON object")?;
    let objects = j
        .get("objects")
        .and_then(|o| o.as_array())
        .context("its JSON has no `objects` array")?;
    let mut clusters = Vec::with_capacity(objects.len());
    for (k, o) in objects.iter().enumerate() {
        let idx = o
            .get("indices")
            .and_then(|i| i.as_array())
            .with_context(|| format!("objects[{k}] has no `indices` array (pass --indices)"))?;
        let mut c = Vec::with_capacity(idx.len());
        for (m, v) in idx.iter().enumerate() {
            match v.as_u64() {
                Some(i) if (i as usize) < n => c.push(i as u32),
                _ => bail!(
                    "objects[{k}].indices[{m}] = {v}: not a point index of a cloud of {n} points"
                ),
            }
        }
        clusters.push(c);
    }
    let ms = j
        .get("timings_ms")
        .and_then(|t| t.get("total"))
        .and_then(|t| t.as_f64());
    Ok((clusters, ms))
}

/// Ours beside another segmenter's, per subset: recall, precision, over- and under-segmented,
/// mean IoU and the median time per cloud.
pub fn side_by_side(ours: &[SceneScore], theirs: &[SceneScore], name: &str) -> String {
    let mut s = format!(
        "| subset | scenes | objects | {name} recall | precision | over / under | mean IoU | median ms | primgrasp recall | precision | over / under | mean IoU | median ms |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    );
    let theirs_rows = summarise(theirs);
    for r in summarise(ours) {
        let Some(t) = theirs_rows.iter().find(|t| t.subset == r.subset) else {
            continue;
        };
        let cell = |x: &Summary| {
            format!(
                "{}/{} = {:.3} | {}/{} = {:.3} | {} / {} | {:.3} | {:.1}",
                x.found,
                x.objects,
                x.recall,
                x.matched_clusters,
                x.clusters,
                x.precision,
                x.over_segmented,
                x.under_segmented,
                x.mean_iou,
                x.median_segment_ms
            )
        };
        s += &format!(
            "| {} | {} | {} | {} | {} |\n",
            r.subset,
            r.scenes,
            r.objects,
            cell(t),
            cell(&r)
        );
    }
    s
}

/// One row of the table: a subset, or all scenes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The subset (`all` for every scene).
    pub subset: String,
    /// Scenes.
    pub scenes: usize,
    /// Labelled objects.
    pub objects: usize,
    /// Of them found.
    pub found: usize,
    /// Clusters returned.
    pub clusters: usize,
    /// Of them matched.
    pub matched_clusters: usize,
    /// found / objects.
    pub recall: f64,
    /// matched_clusters / clusters (1 when no cluster was returned and no object labelled).
    pub precision: f64,
    /// Objects split across clusters.
    pub over_segmented: usize,
    /// Clusters holding two objects or more.
    pub under_segmented: usize,
    /// Mean IoU of the matches.
    pub mean_iou: f64,
    /// Median `segment` time per cloud, ms.
    pub median_segment_ms: f64,
}

/// The table: one row per subset (in order of first appearance), then `all`.
pub fn summarise(scenes: &[SceneScore]) -> Vec<Summary> {
    let mut names: Vec<String> = Vec::new();
    for s in scenes {
        if !names.contains(&s.subset) {
            names.push(s.subset.clone());
        }
    }
    let mut rows: Vec<Summary> = names
        .iter()
        .map(|n| summary(n, scenes.iter().filter(|s| &s.subset == n)))
        .collect();
    if names.len() > 1 {
        rows.push(summary("all", scenes.iter()));
    }
    rows
}

fn summary<'a>(name: &str, scenes: impl Iterator<Item = &'a SceneScore>) -> Summary {
    let scenes: Vec<&SceneScore> = scenes.collect();
    let objects: Vec<&ObjectScore> = scenes.iter().flat_map(|s| &s.objects).collect();
    let found: Vec<&&ObjectScore> = objects.iter().filter(|o| o.found).collect();
    let clusters: usize = scenes.iter().map(|s| s.clusters).sum();
    let matched: usize = scenes.iter().map(|s| s.matched_clusters).sum();
    let ratio = |a: usize, b: usize| if b == 0 { 1.0 } else { a as f64 / b as f64 };
    let mut ms: Vec<f64> = scenes.iter().map(|s| s.segment_ms).collect();
    ms.sort_by(f64::total_cmp);
    Summary {
        subset: name.into(),
        scenes: scenes.len(),
        objects: objects.len(),
        found: found.len(),
        clusters,
        matched_clusters: matched,
        recall: ratio(found.len(), objects.len()),
        precision: ratio(matched, clusters),
        over_segmented: objects.iter().filter(|o| o.over_segmented).count(),
        under_segmented: scenes.iter().map(|s| s.under_segmented_clusters).sum(),
        mean_iou: if found.is_empty() {
            0.0
        } else {
            found.iter().map(|o| o.best_iou).sum::<f64>() / found.len() as f64
        },
        median_segment_ms: ms.get(ms.len() / 2).copied().unwrap_or(0.0),
    }
}

/// The table as text, then every object not found with its best IoU and why.
pub fn table(scenes: &[SceneScore]) -> String {
    let mut s = String::from(
        "| subset | scenes | objects | recall | precision | over-seg. objects | under-seg. clusters | mean IoU | median segment ms |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in summarise(scenes) {
        s += &format!(
            "| {} | {} | {} | {}/{} = {:.3} | {}/{} = {:.3} | {} | {} | {:.3} | {:.1} |\n",
            r.subset,
            r.scenes,
            r.objects,
            r.found,
            r.objects,
            r.recall,
            r.matched_clusters,
            r.clusters,
            r.precision,
            r.over_segmented,
            r.under_segmented,
            r.mean_iou,
            r.median_segment_ms
        );
    }
    let misses: Vec<String> = scenes
        .iter()
        .flat_map(|sc| {
            sc.objects.iter().filter(|o| !o.found).map(move |o| {
                let why = match (o.over_segmented, o.under_segmented) {
                    (true, true) => "split, and merged with another object",
                    (true, false) => "split across clusters",
                    (false, true) => "merged with another object",
                    (false, false) => "mostly unclustered or cut short",
                };
                format!(
                    "  {} object {} ({} points): best IoU {:.2}, {why}",
                    sc.file, o.id, o.points, o.best_iou
                )
            })
        })
        .collect();
    if !misses.is_empty() {
        s += &format!("not found ({}):\n{}\n", misses.len(), misses.join("\n"));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(objs: &[(u32, std::ops::Range<u32>)]) -> BTreeMap<u32, Vec<u32>> {
        objs.iter()
            .map(|(k, r)| (*k, r.clone().collect()))
            .collect()
    }

    #[test]
    fn a_perfect_segmentation_finds_every_object_once() {
        let t = truth(&[(2, 0..100), (3, 100..150)]);
        let (o, matched, under) = score(&t, &[(100..150).collect(), (0..100).collect()]);
        assert!(o
            .iter()
            .all(|o| o.found && o.best_iou == 1.0 && !o.over_segmented));
        assert_eq!((matched, under), (2, 0));
    }

    #[test]
    fn a_merged_pair_is_one_under_segmented_cluster_and_finds_the_larger_only() {
        let t = truth(&[(2, 0..100), (3, 100..150)]);
        let (o, matched, under) = score(&t, &[(0..150).collect()]);
        // IoU 100/150 for object 2 (found), 50/150 for object 3 (not).
        assert!(o[0].found && (o[0].best_iou - 2.0 / 3.0).abs() < 1e-12);
        assert!(!o[1].found && (o[1].best_iou - 1.0 / 3.0).abs() < 1e-12);
        assert!(o[0].under_segmented && o[1].under_segmented);
        assert_eq!((matched, under), (1, 1));
    }

    #[test]
    fn a_split_object_is_over_segmented_and_found_only_by_a_piece_over_half() {
        let t = truth(&[(2, 0..100)]);
        let (o, matched, _) = score(&t, &[(0..60).collect(), (60..100).collect()]);
        assert!(o[0].found && o[0].over_segmented && (o[0].best_iou - 0.6).abs() < 1e-12);
        assert_eq!(matched, 1);
        let (o, matched, _) = score(
            &t,
            &[(0..45).collect(), (45..100).collect(), (200..300).collect()],
        );
        assert!(o[0].found && (o[0].best_iou - 0.55).abs() < 1e-12);
        assert_eq!(matched, 1, "the background cluster matches nothing");
        let (o, _, _) = score(
            &t,
            &[(0..40).collect(), (40..80).collect(), (80..100).collect()],
        );
        assert!(!o[0].found && o[0].over_segmented && (o[0].best_iou - 0.4).abs() < 1e-12);
    }

    #[test]
    fn one_cluster_matches_one_object_at_most() {
        // Objects of 90 and 10 points in one cluster of 100: the first has IoU 0.9 and takes
        // it; the second (IoU 0.1) is left unmatched.
        let t = truth(&[(2, 0..90), (3, 90..100)]);
        let (o, matched, _) = score(&t, &[(0..100).collect()]);
        assert!(o[0].found && !o[1].found);
        assert_eq!(matched, 1);
    }

    #[test]
    fn mosd_names_give_their_subsets() {
        for (f, s) in [
            ("learn0.pcd", Some("boxes")),
            ("learn16.pcd", Some("boxes")),
            ("learn17.pcd", Some("stacked")),
            ("learn32.pcd", Some("occluded")),
            ("learn44.pcd", Some("cylindric")),
            ("learn45.pcd", None),
            ("test55.pcd", Some("complex")),
            ("test45.pcd", Some("mixed")),
            ("test18.pcd", Some("stacked")),
            ("scan.pcd", None),
        ] {
            assert_eq!(mosd_subset(Path::new(f)), s, "{f}");
        }
        let mut v = [
            PathBuf::from("d/learn10.pcd"),
            PathBuf::from("d/learn2.pcd"),
        ];
        v.sort_by_key(|f| natural_key(f));
        assert_eq!(v[0], PathBuf::from("d/learn2.pcd"));
    }

    #[test]
    fn a_plateau_is_left_at_its_middle() {
        // 3 × 3, all tied: the centre has 8 tied neighbours, an edge's middle 5, a corner 3.
        assert_eq!(plateau_middle(&[1.0; 9], &[3, 3]), 4);
        // One worse corner (index 0): the centre still has the most (7).
        let mut s = [1.0; 9];
        s[0] = 0.5;
        assert_eq!(plateau_middle(&s, &[3, 3]), 4);
        // The best alone beats a larger plateau of lower scores.
        let s = [0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 1.0];
        assert_eq!(plateau_middle(&s, &[3, 3]), 8);
        // 1-D: a plateau over 0..=3 of 5 values; 1 and 2 have two tied neighbours each, and the
        // earlier wins; 4 is worse.
        assert_eq!(plateau_middle(&[1.0, 1.0, 1.0, 1.0, 0.0], &[5]), 1);
        // Along the last (fastest) parameter only: shape [2, 3], the row 0 tied at the top.
        assert_eq!(plateau_middle(&[1.0, 1.0, 1.0, 0.0, 0.0, 0.0], &[2, 3]), 1);
        // Along the first only: shape [3, 2], the first column tied.
        assert_eq!(plateau_middle(&[1.0, 0.0, 1.0, 0.0, 1.0, 0.0], &[3, 2]), 2);
    }

    #[test]
    fn a_grid_of_the_wrong_shape_is_refused() {
        let e = cross_validate_grid(&[], &vec![SegmentParams::default(); 2], &[3])
            .err()
            .map(|e| e.to_string());
        assert_eq!(
            e.as_deref(),
            Some("a grid of shape [3] has 3 settings, but 2 were given")
        );
    }
}

/// The score the parameter sweeps maximise, fixed before any sweep: (found objects + matched
/// clusters) / (objects + clusters), pooled over `scenes` (recall and precision weighed
/// together).
pub fn sweep_score(scenes: &[&SceneScore]) -> f64 {
    let (mut good, mut all) = (0usize, 0usize);
    for s in scenes {
        good += s.objects.iter().filter(|o| o.found).count() + s.matched_clusters;
        all += s.objects.len() + s.clusters;
    }
    good as f64 / all.max(1) as f64
}

/// A leave-one-scene-out cross-validation of `segment`'s parameters ([`cross_validate`]).
#[derive(Debug, Clone)]
pub struct CrossValidation {
    /// Every setting's scores, scene by scene (`results[g][scene]`).
    pub results: Vec<Vec<SceneScore>>,
    /// Each scene segmented with the setting chosen on the other scenes.
    pub held_out: Vec<SceneScore>,
    /// How many folds chose each setting.
    pub chosen: Vec<usize>,
    /// The setting with the best score on all scenes.
    pub fitted: usize,
}

/// For each scene of `files`, the setting of `grid` with the best [`sweep_score`] on the other
/// scenes segments it; ties go to the earlier setting. Every setting runs on every scene once
/// (a scene's result does not depend on the others).
pub fn cross_validate(files: &[PathBuf], grid: &[SegmentParams]) -> Result<CrossValidation> {
    cross_validate_with(files, grid, &|scores: &[f64]| {
        let top = scores.iter().copied().fold(f64::MIN, f64::max);
        scores.iter().position(|&s| s == top).unwrap_or(0)
    })
}

/// [`cross_validate`] over a full grid of `shape` (the number of values of each parameter, the
/// last varying fastest, as nested loops build it), where ties go to the middle of the plateau:
/// the tied setting with the most tied neighbours in the grid (one step or none along each
/// parameter), then the earlier. Settings that segment the training scenes alike are told apart
/// by how far they sit from a setting that does worse, not by the grid's order.
pub fn cross_validate_grid(
    files: &[PathBuf],
    grid: &[SegmentParams],
    shape: &[usize],
) -> Result<CrossValidation> {
    let cells: usize = shape.iter().product();
    if cells != grid.len() || shape.is_empty() {
        bail!(
            "a grid of shape {shape:?} has {cells} settings, but {} were given",
            grid.len()
        );
    }
    cross_validate_with(files, grid, &|scores: &[f64]| plateau_middle(scores, shape))
}

/// The index of [`cross_validate_grid`]'s choice among `scores` laid out on a grid of `shape`.
pub fn plateau_middle(scores: &[f64], shape: &[usize]) -> usize {
    let top = scores.iter().copied().fold(f64::MIN, f64::max);
    let tied = |g: usize| scores[g] == top;
    let coords = |mut g: usize| {
        let mut c = vec![0usize; shape.len()];
        for (d, &n) in shape.iter().enumerate().rev() {
            c[d] = g % n;
            g /= n;
        }
        c
    };
    let index = |c: &[usize]| c.iter().zip(shape).fold(0, |g, (&x, &n)| g * n + x);
    let neighbours = |g: usize| {
        let c = coords(g);
        // Every offset in {-1, 0, 1}^d but the zero one.
        let mut count = 0;
        for k in 0..3usize.pow(shape.len() as u32) {
            let (mut k, mut n, mut zero) = (k, c.clone(), true);
            let mut inside = true;
            for (d, x) in n.iter_mut().enumerate() {
                let step = k % 3;
                k /= 3;
                zero &= step == 1;
                match step {
                    0 if *x == 0 => inside = false,
                    0 => *x -= 1,
                    2 if *x + 1 == shape[d] => inside = false,
                    2 => *x += 1,
                    _ => {}
                }
            }
            if inside && !zero && tied(index(&n)) {
                count += 1;
            }
        }
        count
    };
    let mut best = (0, None::<usize>);
    for g in (0..scores.len()).filter(|&g| tied(g)) {
        let n = neighbours(g);
        if best.1.is_none_or(|b| n > b) {
            best = (g, Some(n));
        }
    }
    best.0
}

/// The cross-validation of [`cross_validate`], choosing among the settings' training scores with
/// `pick`.
fn cross_validate_with(
    files: &[PathBuf],
    grid: &[SegmentParams],
    pick: &dyn Fn(&[f64]) -> usize,
) -> Result<CrossValidation> {
    let results: Vec<Vec<SceneScore>> = grid
        .iter()
        .map(|p| run(files, None, p))
        .collect::<Result<_>>()?;
    let best = |keep: &dyn Fn(usize) -> bool| {
        let scores: Vec<f64> = results
            .iter()
            .map(|r| {
                let s: Vec<&SceneScore> = (0..files.len())
                    .filter(|&i| keep(i))
                    .map(|i| &r[i])
                    .collect();
                sweep_score(&s)
            })
            .collect();
        pick(&scores)
    };
    let mut chosen = vec![0usize; grid.len()];
    let held_out: Vec<SceneScore> = (0..files.len())
        .map(|k| {
            let b = best(&|i| i != k);
            chosen[b] += 1;
            results[b][k].clone()
        })
        .collect();
    let fitted = best(&|_| true);
    Ok(CrossValidation {
        results,
        held_out,
        chosen,
        fitted,
    })
}

/// The report of a [`cross_validate`] run: the fitted and the held-out tables, which setting
/// (named by `names`) each fold chose, and the tables of `baselines` (name, scores).
pub fn cross_validation_report(
    cv: &CrossValidation,
    names: &[String],
    baselines: &[(&str, &[SceneScore])],
) -> String {
    use std::fmt::Write;
    let all = |s: &[SceneScore]| sweep_score(&s.iter().collect::<Vec<_>>());
    let mut out = String::new();
    let n = cv.held_out.len();
    let _ = writeln!(out, "settings: {}", names.len());
    for (name, r) in names.iter().zip(&cv.results) {
        let _ = writeln!(out, "  {name}: score {:.4}", all(r));
    }
    let f = &cv.results[cv.fitted];
    let _ = writeln!(
        out,
        "fitted on all {n} scenes: {}, score {:.4}:\n{}",
        names[cv.fitted],
        all(f),
        table(f)
    );
    let _ = writeln!(
        out,
        "leave-one-scene-out (each scene segmented with the setting chosen on the other {}), score {:.4}:\n{}",
        n.saturating_sub(1),
        all(&cv.held_out),
        table(&cv.held_out)
    );
    for (g, c) in cv.chosen.iter().enumerate().filter(|(_, c)| **c > 0) {
        let _ = writeln!(out, "  chosen for {c} of {n} folds: {}", names[g]);
    }
    for (name, r) in baselines {
        let _ = writeln!(out, "{name}, score {:.4}:\n{}", all(r), table(r));
    }
    out
}
