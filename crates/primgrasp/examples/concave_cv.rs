//! Leave-one-scene-out cross-validation of the concave split's parameters over labelled clouds
//! (the mOSD learn split): for each held-out scene, the grid setting with the best score on the
//! other scenes segments it; the held-out results summed are the cross-validated table. The
//! score, fixed before the sweep, is `evalsegment::sweep_score`: (found objects + matched
//! clusters) / (objects + clusters), pooled over the training scenes (recall and precision
//! weighed together); ties go to the earlier setting in the grid, whose first entry is the
//! default.
//!
//! `cargo run --release -p primgrasp --example concave_cv -- ../shared/data/clouds/mosd_learn
//! ../shared/data/clouds/learn{10,33,44}.pcd`
use primgrasp::evalsegment::{cloud_files, cross_validate, cross_validation_report, run};
use primgrasp_segment::concave::ConcaveSplit;
use primgrasp_segment::SegmentParams;
use std::path::PathBuf;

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
    let params: Vec<SegmentParams> = grid
        .iter()
        .map(|c| SegmentParams {
            split_concave: Some(*c),
            ..Default::default()
        })
        .collect();
    let cv = cross_validate(&files, &params)?;
    let off = run(
        &files,
        None,
        &SegmentParams {
            split_concave: None,
            ..Default::default()
        },
    )?;
    let names: Vec<String> = grid.iter().map(|c| format!("{c:?}")).collect();
    print!(
        "{}",
        cross_validation_report(&cv, &names, &[("without the concave split", &off)])
    );
    Ok(())
}
