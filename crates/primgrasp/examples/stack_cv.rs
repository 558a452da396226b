//! Leave-one-scene-out cross-validation of the stack split's level test
//! (`primgrasp_segment::stack::StackSplit::level_deg`) over labelled clouds (the mOSD learn
//! split), as `concave_cv` does for the concave split, with the same score
//! (`evalsegment::sweep_score`); ties go to the earlier setting, the default first.
//!
//! `cargo run --release -p primgrasp --example stack_cv -- ../shared/data/clouds/mosd_learn
//! ../shared/data/clouds/learn{10,33,44}.pcd`
use primgrasp::evalsegment::{cloud_files, cross_validate, cross_validation_report, run};
use primgrasp_segment::stack::StackSplit;
use primgrasp_segment::SegmentParams;
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let inputs: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    let files = cloud_files(&inputs)?;
    let d = StackSplit::default();
    let mut grid = vec![d];
    // 45°: the up-facing test's own bound, so no level test at all.
    for level_deg in [10.0, 15.0, 20.0, 25.0, 30.0, 45.0] {
        let c = StackSplit { level_deg, ..d };
        if c != d {
            grid.push(c);
        }
    }
    let params: Vec<SegmentParams> = grid
        .iter()
        .map(|c| SegmentParams {
            split_stacked: Some(*c),
            ..Default::default()
        })
        .collect();
    let cv = cross_validate(&files, &params)?;
    let off = run(
        &files,
        None,
        &SegmentParams {
            split_stacked: None,
            ..Default::default()
        },
    )?;
    let names: Vec<String> = grid
        .iter()
        .map(|c| format!("level_deg {}", c.level_deg))
        .collect();
    print!(
        "{}",
        cross_validation_report(&cv, &names, &[("without the stack split", &off)])
    );
    Ok(())
}
