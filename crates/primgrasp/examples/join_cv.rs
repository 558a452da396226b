//! Leave-one-scene-out cross-validation of the join's parameters (`primgrasp_segment::join`)
//! over labelled clouds (the mOSD learn split), as `concave_cv` does for the concave split, with
//! the same score (`evalsegment::sweep_score`). Ties go to the middle of the plateau
//! (`evalsegment::cross_validate_grid`: the tied setting with the most tied neighbours in the
//! grid, then the earlier in its ascending order), not to the default, so that the held-out
//! figure does not depend on which setting was made the default. `--earlier` sends ties to the
//! earlier setting instead, as before 2026-12-24.
//!
//! `cargo run --release -p primgrasp --example join_cv -- ../shared/data/clouds/mosd_learn
//! ../shared/data/clouds/learn{10,33,44}.pcd`
use primgrasp::evalsegment::{
    cloud_files, cross_validate, cross_validate_grid, cross_validation_report, run,
};
use primgrasp_segment::join::JoinParts;
use primgrasp_segment::SegmentParams;
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let earlier = args.iter().any(|a| a == "--earlier");
    let inputs: Vec<PathBuf> = args
        .iter()
        .filter(|a| *a != "--earlier")
        .map(PathBuf::from)
        .collect();
    let files = cloud_files(&inputs)?;
    let d = JoinParts::default();
    let mut grid = Vec::new();
    for top_tol in [0.01, 0.015, 0.025] {
        for edge_tol in [0.02, 0.03, 0.05] {
            for circle_tol in [0.006, 0.008, 0.01] {
                for rim_band in [0.015, 0.02, 0.03] {
                    for bend_tol in [0.15, 0.3, 0.45] {
                        grid.push(JoinParts {
                            top_tol,
                            edge_tol,
                            circle_tol,
                            rim_band,
                            bend_tol,
                            ..d
                        });
                    }
                }
            }
        }
    }
    let params: Vec<SegmentParams> = grid
        .iter()
        .map(|c| SegmentParams {
            join_parts: Some(*c),
            ..Default::default()
        })
        .collect();
    let cv = if earlier {
        cross_validate(&files, &params)?
    } else {
        cross_validate_grid(&files, &params, &[3, 3, 3, 3, 3])?
    };
    let default = run(&files, None, &SegmentParams::default())?;
    let off = run(
        &files,
        None,
        &SegmentParams {
            join_parts: None,
            ..Default::default()
        },
    )?;
    let names: Vec<String> = grid.iter().map(|c| format!("{c:?}")).collect();
    print!(
        "{}",
        cross_validation_report(
            &cv,
            &names,
            &[
                (format!("the default, {d:?}").as_str(), &default),
                ("without the join", &off)
            ]
        )
    );
    Ok(())
}
