//! Leave-one-scene-out cross-validation of the concave split's colour creases
//! (`primgrasp_segment::concave::ColourCrease`: the least normal angle and the colour difference
//! across a shallow concave edge) over labelled clouds with colour (the mOSD learn split), as
//! `concave_cv` does for the depth creases, with the same score (`evalsegment::sweep_score`);
//! ties go to the earlier setting, the default first. Depth alone (no colour creases) is in the
//! grid too, so the folds may choose it.
//!
//! `cargo run --release -p primgrasp --example colour_cv -- ../shared/data/clouds/mosd_learn
//! ../shared/data/clouds/learn{10,33,44}.pcd`
use primgrasp::evalsegment::{cloud_files, cross_validate, cross_validation_report};
use primgrasp_segment::concave::{ColourCrease, ConcaveSplit};
use primgrasp_segment::SegmentParams;
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let inputs: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    let files = cloud_files(&inputs)?;
    let d = ColourCrease::default();
    let mut grid: Vec<Option<ColourCrease>> = vec![Some(d)];
    for crease_deg in [4.0, 8.0, 12.0, 16.0] {
        for delta_e in [10.0, 20.0, 30.0, 40.0] {
            let c = ColourCrease {
                crease_deg,
                delta_e,
            };
            if c != d {
                grid.push(Some(c));
            }
        }
    }
    grid.push(None);
    let params: Vec<SegmentParams> = grid
        .iter()
        .map(|c| SegmentParams {
            split_concave: Some(ConcaveSplit {
                colour: *c,
                ..Default::default()
            }),
            ..Default::default()
        })
        .collect();
    let cv = cross_validate(&files, &params)?;
    let names: Vec<String> = grid
        .iter()
        .map(|c| match c {
            Some(c) => format!("colour creases from {}° at ΔE {}", c.crease_deg, c.delta_e),
            None => "depth alone".into(),
        })
        .collect();
    print!("{}", cross_validation_report(&cv, &names, &[]));
    Ok(())
}
