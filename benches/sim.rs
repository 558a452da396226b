//! Criterion benchmark of the physics replay (`crates/sim`): one simulated pick of each of two
//! pick scenes (a can-sized cylinder among three primitives, and a can beside a mug), the plan
//! made once, at the default stiff contacts. `cargo bench -p primgrasp --bench sim`;
//! `primgrasp bench sim` prints every pick scene as a table with the real-time factor.
#![allow(missing_docs, clippy::expect_used)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use primgrasp::simcmd::{sim_params, sim_setup, simulate, SimPlan};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

fn picks(c: &mut Criterion) {
    primgrasp_ompl_sys::set_log_level(primgrasp_ompl_sys::log::ERROR);
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut g = c.benchmark_group("sim");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(1));
    for name in ["three_primitives", "mug_and_can"] {
        let path = root.join("scenes/pick").join(format!("{name}.toml"));
        let setup = sim_setup(&path, Some(1)).expect("a pick scene with ground truth");
        let out = primgrasp::pickcmd::run_pick(&setup.input, true).expect("pick");
        let plan = SimPlan::from_plan(out.plan.as_ref().expect("a plan"));
        let mut params = sim_params(&setup.input, 0.6, 1.0).expect("params");
        params.frame_every_s = 0.0;
        let hulls = primgrasp_sim::LinkHulls::load(&setup.input.robot).expect("hulls");
        let scene =
            primgrasp_sim::SimScene::new(&setup.spec, &mut Default::default()).expect("scene");
        let simulated = plan.points.len() as f64 * plan.dt + params.hold_s;
        eprintln!("sim/{name}: {simulated:.1} s simulated per iteration");
        g.bench_with_input(BenchmarkId::new("pick", name), &(), |b, _| {
            b.iter(|| {
                simulate(
                    &setup,
                    &scene,
                    &hulls,
                    black_box(&plan),
                    &params,
                    "the plan",
                )
                .expect("simulate")
            })
        });
    }
    g.finish();
}

criterion_group!(benches, picks);
criterion_main!(benches);
