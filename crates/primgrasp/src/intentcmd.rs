//! `primgrasp intent` (track a teleoperation log against detected grasps) and
//! `primgrasp eval intent` (a simulated-operator study).

use anyhow::{bail, Context, Result};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use primgrasp_cloud::frames::pose_from_xyz_xyzw;
use primgrasp_grasp::intent::{
    nearest_equivalent, Candidate, IntentParams, IntentTracker, Mode, Symmetry,
};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use serde::Serialize;
use std::path::Path;

/// A candidate with its name, as read from `detect --json`.
#[derive(Debug, Clone)]
pub struct NamedCandidate {
    /// The candidate.
    pub candidate: Candidate,
    /// `object N kind label`.
    pub name: String,
}

/// The symmetry of a grasp of a primitive (as its TSR has it).
pub fn symmetry(primitive: &str, upright: bool, label: &str) -> Symmetry {
    match (primitive, label) {
        ("sphere", _) => Symmetry::FreeYaw,
        ("cylinder", "top") if upright => Symmetry::FreeYaw,
        _ => Symmetry::Flip,
    }
}

/// Reads the grasps of a `detect --json` file, objects in order and each object's grasps in
/// order.
pub fn read_grasps(path: &Path) -> Result<Vec<NamedCandidate>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the grasps", path.display()))?;
    parse_grasps(&text, path)
}

/// Parses the text of a `detect --json` file (`path` names it in messages).
pub fn parse_grasps(text: &str, path: &Path) -> Result<Vec<NamedCandidate>> {
    let v: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| anyhow::anyhow!("{}: not JSON: {e}", path.display()))?;
    let objects = v["objects"].as_array().with_context(|| {
        format!(
            "{}: objects: expected the output of `primgrasp detect --json`",
            path.display()
        )
    })?;
    let mut out = Vec::new();
    for (i, o) in objects.iter().enumerate() {
        let prim = o["primitive"].as_str().unwrap_or("");
        let upright = o["fit"]["upright"].as_bool().unwrap_or(false);
        for (j, g) in o["grasps"]
            .as_array()
            .map(Vec::as_slice)
            .unwrap_or(&[])
            .iter()
            .enumerate()
        {
            let what = format!("{}: objects[{i}].grasps[{j}]", path.display());
            let num = |k: &str, n: usize| -> Result<Vec<f64>> {
                let a: Option<Vec<f64>> = g[k]
                    .as_array()
                    .map(|a| a.iter().filter_map(serde_json::Value::as_f64).collect());
                match a {
                    Some(a) if a.len() == n => Ok(a),
                    _ => bail!("{what}.{k}: expected {n} numbers"),
                }
            };
            let p = num("position", 3)?;
            let q = num("orientation_xyzw", 4)?;
            let (pose, _) =
                pose_from_xyz_xyzw(&what, [p[0], p[1], p[2]], [q[0], q[1], q[2], q[3]])?;
            let label = g["label"].as_str().unwrap_or("");
            out.push(NamedCandidate {
                candidate: Candidate {
                    position: pose.translation.vector,
                    rotation: pose.rotation,
                    symmetry: symmetry(prim, upright, label),
                },
                name: format!(
                    "object {} {} {}",
                    o["id"].as_u64().unwrap_or(i as u64),
                    prim,
                    label
                ),
            });
        }
    }
    if out.is_empty() {
        bail!(
            "{}: no grasps in it: the intent tracker needs at least one candidate",
            path.display()
        );
    }
    Ok(out)
}

/// Reads a `t,x,y,z,qx,qy,qz,qw` CSV (header required; columns by name).
pub fn read_poses_csv(path: &Path) -> Result<Vec<(f64, Isometry3<f64>)>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the poses", path.display()))?;
    parse_poses_csv(&text, path)
}

/// Parses the text of a poses CSV (`path` names it in messages).
pub fn parse_poses_csv(text: &str, path: &Path) -> Result<Vec<(f64, Isometry3<f64>)>> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().with_context(|| {
        format!(
            "{}: empty file: expected a header t,x,y,z,qx,qy,qz,qw",
            path.display()
        )
    })?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let names = ["t", "x", "y", "z", "qx", "qy", "qz", "qw"];
    let mut idx = [0usize; 8];
    for (k, n) in names.iter().enumerate() {
        idx[k] = cols.iter().position(|c| c == n).with_context(|| {
            format!(
                "{}:1: missing column {n:?} (header must name t,x,y,z,qx,qy,qz,qw)",
                path.display()
            )
        })?;
    }
    let mut out: Vec<(f64, Isometry3<f64>)> = Vec::new();
    for (ln, line) in lines {
        let at = format!("{}:{}", path.display(), ln + 1);
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let mut v = [0.0; 8];
        for k in 0..8 {
            let s = f
                .get(idx[k])
                .with_context(|| format!("{at}: column {:?} missing", names[k]))?;
            v[k] = s
                .parse::<f64>()
                .map_err(|_| anyhow::anyhow!("{at}: {}: {s:?} is not a number", names[k]))?;
        }
        if let Some((t0, _)) = out.last() {
            if v[0] < *t0 {
                bail!(
                    "{at}: t = {} is before the previous row's {t0}: time must not go back",
                    v[0]
                );
            }
        }
        let (pose, warn) = pose_from_xyz_xyzw(&at, [v[1], v[2], v[3]], [v[4], v[5], v[6], v[7]])?;
        if let Some(w) = warn {
            eprintln!("warning: {w}");
        }
        out.push((v[0], pose));
    }
    if out.is_empty() {
        bail!("{}: no pose rows after the header", path.display());
    }
    Ok(out)
}

/// `intent --json`.
#[derive(Debug, Serialize)]
pub struct IntentJson {
    /// g*.
    pub final_index: usize,
    /// [t, c_0, c_1, …] per pose.
    pub confidence: Vec<Vec<f64>>,
    /// Table VI between g* and the last pose.
    pub table6: Table6,
    /// `bayes` or `paper`.
    pub mode: &'static str,
}

/// The paper's Table VI quantities.
#[derive(Debug, Serialize, Clone, Copy)]
pub struct Table6 {
    /// deg.
    pub d_r_deg: f64,
    /// deg.
    pub d_p_deg: f64,
    /// deg.
    pub d_y_deg: f64,
    /// cm.
    pub d_t_cm: f64,
}

impl Table6 {
    fn from(v: [f64; 4]) -> Self {
        Table6 {
            d_r_deg: v[0],
            d_p_deg: v[1],
            d_y_deg: v[2],
            d_t_cm: v[3],
        }
    }
}

/// Runs `intent`.
pub fn run_intent(grasps: &Path, poses: &Path, json: bool, mode: Mode) -> Result<()> {
    let cands = read_grasps(grasps)?;
    let log = read_poses_csv(poses)?;
    let params = IntentParams {
        mode,
        ..IntentParams::default()
    };
    let mut t = IntentTracker::new(cands.iter().map(|c| c.candidate).collect(), params)?;
    let mut rows = Vec::with_capacity(log.len());
    for (time, pose) in &log {
        t.update(*time, pose)
            .map_err(|e| anyhow::anyhow!("{}: {e}", poses.display()))?;
        let mut r = vec![*time];
        r.extend_from_slice(t.confidence());
        rows.push(r);
    }
    let best = t.best();
    let last = log.last().map(|l| l.1).unwrap_or_else(Isometry3::identity);
    let six = Table6::from(t.table_six(best, &last));
    let mode_name = if mode == Mode::Bayes {
        "bayes"
    } else {
        "paper"
    };
    if json {
        // serde_json writes the Table VI names the issue gives.
        let mut j = serde_json::to_value(IntentJson {
            final_index: best,
            confidence: rows,
            table6: six,
            mode: mode_name,
        })?;
        j["table6"] = serde_json::json!({"dR_deg": six.d_r_deg, "dP_deg": six.d_p_deg, "dY_deg": six.d_y_deg, "dT_cm": six.d_t_cm});
        println!("{}", serde_json::to_string(&j)?);
        return Ok(());
    }
    println!(
        "{} grasps, {} poses, {mode_name} tracker",
        cands.len(),
        log.len()
    );
    print!("{:>8}", "t (s)");
    for i in 0..cands.len() {
        print!(" {:>6}", format!("g{i}"));
    }
    println!();
    let step = (rows.len() / 20).max(1);
    for (k, r) in rows.iter().enumerate() {
        if k % step == 0 || k + 1 == rows.len() {
            print!("{:>8.2}", r[0]);
            for c in &r[1..] {
                print!(" {c:>6.3}");
            }
            println!();
        }
    }
    println!("g* = {best}: {}", cands[best].name);
    println!(
        "Table VI (g* vs the last pose): δR {:.1}°, δP {:.1}°, δY {:.1}°, δT {:.1} cm",
        six.d_r_deg, six.d_p_deg, six.d_y_deg, six.d_t_cm
    );
    Ok(())
}

/// The simulated operator's settings.
#[derive(Debug, Clone, Copy)]
pub struct OperatorModel {
    /// Peak translation speed, m/s (joystick translation mode).
    pub v_peak: f64,
    /// Peak rotation speed, rad/s (rotation mode).
    pub w_peak: f64,
    /// Lateral drift amplitude σ, m (perpendicular to the motion, half a sine per segment).
    pub drift: f64,
    /// Overshoot of the final translation, fraction of its length.
    pub overshoot: f64,
    /// Share of the translation done before the first switch to rotation mode.
    pub first_leg: f64,
    /// Pause at each mode switch, s (uniform in [lo, hi]).
    pub pause: [f64; 2],
    /// Residual error of the final pose: σ per axis, m and rad.
    pub residual: [f64; 2],
    /// Sample rate, Hz.
    pub rate_hz: f64,
}

impl Default for OperatorModel {
    fn default() -> Self {
        OperatorModel {
            v_peak: 0.08,
            w_peak: 0.4,
            drift: 0.02,
            overshoot: 0.08,
            first_leg: 0.7,
            pause: [0.3, 1.0],
            residual: [0.02, 3f64.to_radians()],
            rate_hz: 20.0,
        }
    }
}

fn minjerk(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

/// The samples of a simulated path.
struct Recorder {
    t: f64,
    dt: f64,
    out: Vec<(f64, Isometry3<f64>)>,
}

impl Recorder {
    fn push(&mut self, p: Isometry3<f64>) {
        self.out.push((self.t, p));
        self.t += self.dt;
    }

    /// A minimum-jerk translation from `from` to `to` with a sideways drift of `drift` m.
    fn translate(
        &mut self,
        from: &Isometry3<f64>,
        to: Vector3<f64>,
        drift: f64,
        v_peak: f64,
    ) -> Isometry3<f64> {
        let a = from.translation.vector;
        let d = to - a;
        let dur = (1.875 * d.norm() / v_peak).max(self.dt * 2.0);
        let side = d
            .cross(&Vector3::z())
            .try_normalize(1e-9)
            .unwrap_or_else(Vector3::y);
        let steps = (dur / self.dt).ceil() as usize;
        let mut last = *from;
        for k in 1..=steps {
            let tau = k as f64 / steps as f64;
            let p = a + d * minjerk(tau) + side * drift * (std::f64::consts::PI * tau).sin();
            last = Isometry3::from_parts(Translation3::from(p), from.rotation);
            self.push(last);
        }
        last
    }

    /// A minimum-jerk rotation to `to` in place.
    fn rotate(
        &mut self,
        from: &Isometry3<f64>,
        to: &UnitQuaternion<f64>,
        w_peak: f64,
    ) -> Isometry3<f64> {
        let ang = from.rotation.angle_to(to);
        let steps = ((1.875 * ang / w_peak) / self.dt).ceil().max(2.0) as usize;
        let mut last = *from;
        for k in 1..=steps {
            last = Isometry3::from_parts(
                from.translation,
                from.rotation.slerp(to, minjerk(k as f64 / steps as f64)),
            );
            self.push(last);
        }
        last
    }

    fn hold(&mut self, p: &Isometry3<f64>, secs: f64) {
        for _ in 0..(secs / self.dt).round() as usize {
            self.push(*p);
        }
    }
}

/// A mode-switched joystick path from `start` to `goal`: translate most of the way (with
/// drift), pause, rotate (the orientation lags), pause, translate the rest with an overshoot,
/// pause, correct it, and stop at a final pose off the goal by the residual error.
pub fn operator_path<R: Rng>(
    start: &Isometry3<f64>,
    goal: &Isometry3<f64>,
    m: &OperatorModel,
    rng: &mut R,
) -> Vec<(f64, Isometry3<f64>)> {
    let n01 = Normal::new(0.0, 1.0).unwrap_or_else(|_| unreachable!());
    let mut g3 = || Vector3::new(n01.sample(rng), n01.sample(rng), n01.sample(rng));
    let (res_p, res_r) = (g3() * m.residual[0], g3() * m.residual[1]);
    let fin = Isometry3::from_parts(
        Translation3::from(goal.translation.vector + res_p),
        UnitQuaternion::from_scaled_axis(res_r) * goal.rotation,
    );
    let mut r = Recorder {
        t: 0.0,
        dt: 1.0 / m.rate_hz,
        out: Vec::new(),
    };
    r.push(*start);
    let a = start.translation.vector;
    let g = fin.translation.vector;
    let mid = a + (g - a) * m.first_leg;
    let mut cur = r.translate(start, mid, n01.sample(rng) * m.drift, m.v_peak);
    r.hold(&cur, rng.random_range(m.pause[0]..m.pause[1]));
    cur = r.rotate(&cur, &fin.rotation, m.w_peak);
    r.hold(&cur, rng.random_range(m.pause[0]..m.pause[1]));
    let over = g + (g - mid) * m.overshoot;
    cur = r.translate(&cur, over, n01.sample(rng) * m.drift * 0.3, m.v_peak);
    r.hold(&cur, rng.random_range(m.pause[0]..m.pause[1]));
    cur = r.translate(&cur, g, 0.0, m.v_peak);
    r.hold(&cur, 0.5);
    r.out
}

/// One trial's figures.
#[derive(Debug, Clone, Copy)]
pub struct Trial {
    /// g* is the target (or a grasp identical to it) at the end.
    pub correct: bool,
    /// Share of the path after which g* stays correct (0 when it never settles on it).
    pub settled_at: f64,
    /// g* wrong at 25 %, 50 %, 75 % of the path.
    pub wrong_at: [bool; 3],
    /// Table VI between g* and the final pose.
    pub six: [f64; 4],
}

/// Tracks `path` against `cands` with target `target`.
pub fn trial(
    cands: &[Candidate],
    target: usize,
    path: &[(f64, Isometry3<f64>)],
    params: IntentParams,
) -> Result<Trial> {
    let same = |i: usize| {
        i == target
            || ((cands[i].position - cands[target].position).norm() < 1e-3
                && primgrasp_grasp::intent::alignment(&cands[i].rotation, &cands[target]) < 1e-3)
    };
    let mut t = IntentTracker::new(cands.to_vec(), params)?;
    let mut ok = Vec::with_capacity(path.len());
    for (time, p) in path {
        t.update(*time, p)?;
        ok.push(same(t.best()));
    }
    let n = ok.len();
    let last_wrong = ok.iter().rposition(|x| !x);
    let settled_at = match last_wrong {
        None => 0.0,
        Some(k) if k + 1 == n => 1.0,
        Some(k) => (k + 1) as f64 / n as f64,
    };
    let at = |f: f64| !ok[((n - 1) as f64 * f) as usize];
    let fin = path.last().map(|l| l.1).unwrap_or_else(Isometry3::identity);
    Ok(Trial {
        correct: ok[n - 1],
        settled_at,
        wrong_at: [at(0.25), at(0.5), at(0.75)],
        six: t.table_six(t.best(), &fin),
    })
}

fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, (var / n).sqrt())
}

/// `eval intent`: over the built-in synthetic scenes, each feasible grasp as the target.
pub fn eval_intent(trials: usize, seed: u64, quiet: bool) -> Result<()> {
    let robot = crate::robotcmd::load_robot(None)?;
    let gripper = primgrasp_grasp::Gripper::MICO;
    let start = robot.arm.fk(&robot.named("Home")?);
    let model = OperatorModel::default();
    let mut results: Vec<(Mode, Vec<Trial>)> = vec![(Mode::Bayes, vec![]), (Mode::Paper, vec![])];
    let mut targets = 0;
    let mut progress =
        crate::progress::Progress::new("eval intent", "scans", 3 * trials as u64, quiet);
    for name in ["default", "primitives", "mug"] {
        for s in 0..trials as u64 {
            progress.inc();
            let scan =
                primgrasp_synth::render(&primgrasp_synth::SceneSpec::builtin(name)?, seed + s)?;
            let (scene, det, _) = crate::pipeline::detect_scan(&scan, &gripper)?;
            let world = primgrasp_plan::scene_world(&scan.cloud, &scene, 0.05)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            let checker = primgrasp_plan::Checker::new(&robot, world, gripper, Default::default());
            let mut cands = Vec::new();
            let mut feasible = Vec::new();
            for (o, d) in scene.objects.iter().zip(&det) {
                if let Ok((shape, grasps)) = d {
                    let upright = matches!(
                        shape.primitive,
                        primgrasp_shape::classify::Primitive::Cylinder { upright: true, .. }
                    );
                    for (k, g) in grasps.iter().enumerate() {
                        if checker.check(o.id, g, shape, k as u64).is_feasible() {
                            feasible.push(cands.len());
                        }
                        cands.push(Candidate {
                            position: g.base_from_tool.translation.vector,
                            rotation: g.base_from_tool.rotation,
                            symmetry: symmetry(shape.kind.name(), upright, g.label),
                        });
                    }
                }
            }
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ (s + 1) ^ 0x5eed);
            for &target in &feasible {
                targets += 1;
                let goal = Isometry3::from_parts(
                    Translation3::from(cands[target].position),
                    nearest_equivalent(&start.rotation, &cands[target]),
                );
                let path = operator_path(&start, &goal, &model, &mut rng);
                for (mode, v) in results.iter_mut() {
                    v.push(trial(
                        &cands,
                        target,
                        &path,
                        IntentParams {
                            mode: *mode,
                            ..IntentParams::default()
                        },
                    )?);
                }
            }
        }
    }
    progress.finish();
    println!("eval intent: {targets} simulated trials (built-in scenes default, primitives, mug × {trials} seeds; every feasible grasp as the target; start at Home)");
    println!("| tracker | final g* correct | g* settles on the target at (mean share of path) | wrong at 25 % | wrong at 50 % | wrong at 75 % | δR (°) | δP (°) | δY (°) | δT (cm) |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (mode, v) in &results {
        let n = v.len().max(1) as f64;
        let pct = |f: &dyn Fn(&Trial) -> bool| 100.0 * v.iter().filter(|t| f(t)).count() as f64 / n;
        let settled: Vec<f64> = v
            .iter()
            .map(|t| if t.correct { t.settled_at } else { 1.0 })
            .collect();
        let col = |k: usize| {
            let (m, se) = mean_se(&v.iter().map(|t| t.six[k]).collect::<Vec<_>>());
            format!("{m:.1} ± {se:.1}")
        };
        println!(
            "| {} | {:.1} % | {:.2} | {:.1} % | {:.1} % | {:.1} % | {} | {} | {} | {} |",
            if *mode == Mode::Bayes {
                "Bayesian (default)"
            } else {
                "paper score"
            },
            pct(&|t| t.correct),
            mean_se(&settled).0,
            pct(&|t| t.wrong_at[0]),
            pct(&|t| t.wrong_at[1]),
            pct(&|t| t.wrong_at[2]),
            col(0),
            col(1),
            col(2),
            col(3)
        );
    }
    println!(
        "paper (90 trials, 3 users): δT ≈ 4.6 cm, δR 2.6° ± 0.9, δP 0.3° ± 0.8, δY 6.1° ± 1.5"
    );
    Ok(())
}

/// `bench intent`: updates per second with 20 candidates.
pub fn bench_intent() -> Result<()> {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    let cands: Vec<Candidate> = (0..20)
        .map(|i| Candidate {
            position: Vector3::new(
                rng.random_range(0.3..0.6),
                rng.random_range(-0.3..0.3),
                rng.random_range(0.0..0.2),
            ),
            rotation: UnitQuaternion::from_euler_angles(
                rng.random_range(-3.0..3.0),
                rng.random_range(-1.5..1.5),
                rng.random_range(-3.0..3.0),
            ),
            symmetry: [Symmetry::Flip, Symmetry::FreeYaw, Symmetry::None][i % 3],
        })
        .collect();
    let poses: Vec<Isometry3<f64>> = (0..1000)
        .map(|k| {
            let s = k as f64 / 999.0;
            Isometry3::from_parts(
                Translation3::new(0.2 + 0.3 * s, 0.1 * s, 0.4 - 0.3 * s),
                UnitQuaternion::from_euler_angles(s, 0.5 * s, -s),
            )
        })
        .collect();
    for mode in [Mode::Bayes, Mode::Paper] {
        let mut t = IntentTracker::new(
            cands.clone(),
            IntentParams {
                mode,
                ..IntentParams::default()
            },
        )?;
        let mut rates = Vec::new();
        for rep in 0..7 {
            let s = std::time::Instant::now();
            let n = 1_000_000usize;
            for k in 0..n {
                t.update((rep * n + k) as f64 * 0.01, &poses[k % poses.len()])?;
            }
            std::hint::black_box(t.confidence());
            rates.push(n as f64 / s.elapsed().as_secs_f64());
        }
        rates.sort_by(f64::total_cmp);
        println!(
            "intent, {} tracker, 20 candidate grasps, 1 thread: median {:.2} M updates/s over 7 runs of 1,000,000 ({:.0} ns per update)",
            if mode == Mode::Bayes { "Bayesian" } else { "paper-score" },
            rates[3] / 1e6,
            1e9 / rates[3]
        );
    }
    Ok(())
}
