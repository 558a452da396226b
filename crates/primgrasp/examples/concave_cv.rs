//! Leave-one-scene-out cross-validation of the concave split's parameters over labelled clouds
//! (the mOSD learn split): for each held-out scene, the grid setting with the best score on the
//! other scenes segments it; the held-out results summed are the cross-validated table. The
//! score, fixed before the sweep: (found objects + matched clusters) / (objects + clusters),
//! pooled over the training scenes (recall and precision weighed together); ties go to the
//! earlier setting in the grid, whose first entry is the default.
//!
//! `cargo run --release -p primgrasp --example concave_cv -- ../shared/data/clouds/mosd_learn
//! ../shared/data/clouds/learn{10,33,44}.pcd`
use primgrasp::evalsegment::{cloud_files, run, table, SceneScore};
use primgrasp_segment::concave::ConcaveSplit;
use primgrasp_segment::SegmentParams;
use std::path::PathBuf;

fn score(scenes: &[&SceneScore]) -> f64 {
    let (mut good, mut all) = (0usize, 0usize);
    for s in scenes {
        good += s.objects.iter().filter(|o| o.found).count() + s.matched_clusters;
        all += s.objects.len() + s.clusters;
    }
    good as f64 / all.max(1) as f64
}

fn main() -> anyhow::Result<()> {
    let inputs: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    let files = cloud_files(&inputs)?;
    let d = ConcaveSplit::default();
    let mut grid = vec![d];
    for radius in [0.0075, 0.009, 0.012] {
        for crease_deg in [15.0, 25.0, 40.0] {
            for min_fraction in [0.08, 0.12, 0.18] {
                let c = ConcaveSplit {
                    radius,
                    crease_deg,
                    min_fraction,
                    ..d
                };
                if c != d {
                    grid.push(c);
                }
            }
        }
    }
    // Every setting on every scene once (results per scene are independent of the others).
    let results: Vec<Vec<SceneScore>> = grid
        .iter()
        .map(|c| {
            let p = SegmentParams {
                split_concave: Some(*c),
                ..Default::default()
            };
            run(&files, None, &p)
        })
        .collect::<anyhow::Result<_>>()?;
    let off = run(
        &files,
        None,
        &SegmentParams {
            split_concave: None,
            ..Default::default()
        },
    )?;
    let n = files.len();
    let mut held_out = Vec::with_capacity(n);
    let mut chosen = vec![0usize; grid.len()];
    for k in 0..n {
        let best = (0..grid.len())
            .map(|g| {
                let train: Vec<&SceneScore> =
                    (0..n).filter(|&i| i != k).map(|i| &results[g][i]).collect();
                (g, score(&train))
            })
            .fold((0, f64::MIN), |a, b| if b.1 > a.1 { b } else { a })
            .0;
        chosen[best] += 1;
        held_out.push(results[best][k].clone());
    }
    let all: Vec<&SceneScore> = results[0].iter().collect();
    let fitted = (0..grid.len())
        .map(|g| (g, score(&results[g].iter().collect::<Vec<_>>())))
        .fold((0, f64::MIN), |a, b| if b.1 > a.1 { b } else { a });
    println!("settings: {} (the default first: {:?})", grid.len(), d);
    println!("default, score {:.4}:\n{}", score(&all), table(&results[0]));
    println!(
        "fitted on all {n} scenes: {:?}, score {:.4}:\n{}",
        grid[fitted.0],
        fitted.1,
        table(&results[fitted.0])
    );
    println!(
        "leave-one-scene-out (held-out scenes, each segmented with the setting chosen on the other {}), score {:.4}:\n{}",
        n - 1,
        score(&held_out.iter().collect::<Vec<_>>()),
        table(&held_out)
    );
    for (g, c) in chosen.iter().enumerate().filter(|(_, c)| **c > 0) {
        println!("  chosen for {c} of {n} folds: {:?}", grid[g]);
    }
    println!(
        "without the concave split, score {:.4}:\n{}",
        score(&off.iter().collect::<Vec<_>>()),
        table(&off)
    );
    Ok(())
}
