//! Sweep of the intent tracker's scales on straight minimum-jerk paths from Home to each grasp
//! of a detect.json (the README's choice of defaults). Usage: intent_sweep detect.json
use nalgebra::{Isometry3, Translation3};
use primgrasp_grasp::intent::{nearest_equivalent, IntentParams, IntentTracker, Mode};

fn main() -> anyhow::Result<()> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "detect.json".into());
    let cands = primgrasp::intentcmd::read_grasps(std::path::Path::new(&path))?;
    let robot = primgrasp::robotcmd::load_robot(None)?;
    let start = robot.arm.fk(&robot.named("Home")?);
    let cs: Vec<_> = cands.iter().map(|c| c.candidate).collect();
    for mode in [Mode::Bayes, Mode::Paper] {
        for sd in [0.05, 0.1, 0.2] {
            for sa in [0.25, 0.5, 1.0] {
                for (to, wd) in [(0.25, 4.0), (0.25, 8.0), (0.25, 16.0), (0.1, 8.0)] {
                    let p = IntentParams {
                        mode,
                        sigma_d: sd,
                        sigma_a: sa,
                        tau_obs: to,
                        w_dir: wd,
                        ..IntentParams::default()
                    };
                    let mut worst: f64 = 0.0;
                    let mut sum = 0.0;
                    for (target, c) in cs.iter().enumerate() {
                        let goal_r = nearest_equivalent(&start.rotation, c);
                        let mut t = IntentTracker::new(cs.clone(), p)?;
                        let n = 100;
                        let mut best = Vec::new();
                        for k in 0..=n {
                            let tau = k as f64 / n as f64;
                            let s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
                            let pos = start.translation.vector
                                + (c.position - start.translation.vector) * s;
                            t.update(
                                k as f64 * 0.05,
                                &Isometry3::from_parts(
                                    Translation3::from(pos),
                                    start.rotation.slerp(&goal_r, s),
                                ),
                            )?;
                            best.push(t.best());
                        }
                        let lw = best.iter().rposition(|&b| b != target).map_or(0, |k| k + 1)
                            as f64
                            / n as f64;
                        if lw > 0.55 {
                            eprintln!(
                                "  {sd} {sa} {to} {wd}: target {target} {} settles {lw:.2}",
                                cands[target].name
                            );
                        }
                        worst = worst.max(lw);
                        sum += lw;
                    }
                    println!("{mode:?} sigma_d {sd} sigma_a {sa} tau_obs {to} w_dir {wd}: worst {worst:.2} mean {:.2}", sum / cs.len() as f64);
                    if mode == Mode::Paper {
                        break;
                    }
                }
            }
        }
    }
    Ok(())
}
