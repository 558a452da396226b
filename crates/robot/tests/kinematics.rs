//! The MICO model against the published figures (MICO_KINEMATICS.md, "the sheet"): FK test
//! vectors (§3), the DH model (§1.6), k's FK, IK invariants, and errors for bad input.

#![allow(clippy::expect_used, clippy::unwrap_used)]
// The sheet prints its figures to 4 decimals (0.7071, not FRAC_1_SQRT_2).
#![allow(clippy::approx_constant)]

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use primgrasp_robot::{ik::within_tolerance, IkOptions, IkSolver, Robot, RobotError};
use proptest::prelude::*;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::time::Duration;

fn mico_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/mico")
}

fn mico() -> Robot {
    Robot::load(&mico_dir()).expect("robots/mico loads")
}

fn pose(p: [f64; 3], q: [f64; 4]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2])),
    )
}

fn angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b)
}

#[test]
fn fk_matches_the_sheet_test_vectors() {
    let r = mico();
    let home = [4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233];
    let retract = [-1.56695, 2.6189, 0.4688, -1.6088, 0.0904, 1.741];
    let cases: [([f64; 6], [f64; 3], [f64; 4]); 5] = [
        (
            [0.0; 6],
            [0.0000, 0.0671, 0.3969],
            [0.0, 0.0, -0.7071, 0.7071],
        ),
        (
            [PI; 6],
            [0.0000, 0.2567, 0.6727],
            [-0.6124, -0.6124, -0.3536, 0.3536],
        ),
        (
            home,
            [0.2149, -0.2034, 0.4188],
            [0.6443, 0.3207, 0.4235, 0.5502],
        ),
        (
            retract,
            [0.0251, -0.1587, 0.2402],
            [0.8737, 0.0947, -0.0088, 0.4770],
        ),
        (
            [1.0, 2.5, 1.2, -0.5, 0.8, 0.3],
            [-0.1017, 0.1972, 0.4525],
            [0.3885, -0.7340, -0.5350, 0.1553],
        ),
    ];
    let chain = r.k_chain();
    for (q, p, quat) in cases {
        let want = pose(p, quat);
        for (who, got) in [
            ("fast", r.arm.fk(&q)),
            ("k", r.k_fk(&chain, &q).expect("k fk")),
        ] {
            let dp = (got.translation.vector - want.translation.vector).norm();
            // The sheet prints 4 decimals: 0.05 mm of rounding per component at most.
            assert!(
                dp < 1e-4,
                "{who} q={q:?}: position off by {:.3} mm",
                dp * 1e3
            );
            let da = angle_between(&got.rotation, &want.rotation).to_degrees();
            // 4-decimal quaternions carry up to ~0.01° of rounding.
            assert!(da < 0.012, "{who} q={q:?}: rotation off by {da:.4}°");
        }
    }
}

#[test]
fn joint_origins_at_vertical_match_the_sheet() {
    let r = mico();
    let mut poses = Vec::new();
    r.tree.link_poses(&[PI; 6], &mut poses);
    let want = [
        ("m1n6s200_link_1", [0.0, 0.0, 0.1568]),
        ("m1n6s200_link_2", [0.0, -0.0016, 0.2755]),
        ("m1n6s200_link_3", [0.0, -0.0016, 0.5655]),
        ("m1n6s200_link_4", [0.0, 0.0070, 0.6886]),
        ("m1n6s200_link_5", [0.0, 0.0440, 0.7527]),
        ("m1n6s200_link_6", [0.0, 0.1181, 0.7527]),
    ];
    for (link, p) in want {
        let i = r.tree.index(link).expect(link);
        let d = (poses[i].translation.vector - Vector3::from(p)).norm();
        assert!(d < 1e-4, "{link}: {:.3} mm off", d * 1e3);
    }
    // Joint 1's axis in root is −z (sheet §3).
    let l1 = r.tree.index("m1n6s200_link_1").expect("link_1");
    let axis = poses[l1].rotation * Vector3::z();
    assert!((axis + Vector3::z()).norm() < 1e-9);
}

#[test]
fn tool_frame_axes_are_approach_and_closing() {
    // Sheet §2: x_ee = +y_link6 (closing), z_ee = −z_link6 (approach).
    let r = mico();
    let q = [0.3, 2.2, 1.9, -0.4, 0.7, 1.1];
    let mut poses = Vec::new();
    r.tree.link_poses(&q, &mut poses);
    let l6 = poses[r.tree.index("m1n6s200_link_6").expect("link_6")];
    let ee = poses[r.tip];
    assert!((ee.rotation * Vector3::x() - l6.rotation * Vector3::y()).norm() < 1e-9);
    assert!((ee.rotation * Vector3::z() + l6.rotation * Vector3::z()).norm() < 1e-9);
    let back = l6.inverse() * ee;
    assert!((back.translation.vector - Vector3::new(0.0, 0.0, -0.16)).norm() < 1e-12);
    // The tree's tool pose is the arm's.
    let d = (ee.translation.vector - r.arm.fk(&q).translation.vector).norm();
    assert!(d < 1e-12);
}

/// Kinova's classic DH model (sheet §1.6, [K] offsets).
fn dh_fk(q: &[f64; 6]) -> Isometry3<f64> {
    let (d1, d2, d3, d4, d5, d6, e2) = (0.2755, 0.29, 0.1233, 0.0741, 0.0741, 0.16, 0.007);
    let aa = 30f64.to_radians();
    let k = aa.sin() / (2.0 * aa).sin();
    let (d4b, d5b, d6b) = (d3 + k * d4, k * (d4 + d5), k * d5 + d6);
    let rows: [(f64, f64, f64, f64, f64); 6] = [
        (0.0, PI / 2.0, d1, -1.0, 0.0),
        (d2, PI, 0.0, 1.0, -PI / 2.0),
        (0.0, PI / 2.0, -e2, 1.0, PI / 2.0),
        (0.0, 2.0 * aa, -d4b, 1.0, 0.0),
        (0.0, 2.0 * aa, -d5b, 1.0, -PI),
        (0.0, PI, -d6b, 1.0, PI / 2.0),
    ];
    let mut t = Isometry3::identity();
    for (i, (a, alpha, d, sign, off)) in rows.iter().enumerate() {
        let th = sign * q[i] + off;
        t = t
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), th)
            * Translation3::new(0.0, 0.0, *d)
            * Translation3::new(*a, 0.0, 0.0)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), *alpha);
    }
    t
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn urdf_chain_matches_the_dh_model(q in proptest::array::uniform6(-PI..PI)) {
        let r = mico();
        let a = r.arm.fk(&q);
        let b = dh_fk(&q);
        let dp = (a.translation.vector - b.translation.vector).norm();
        prop_assert!(dp < 3e-4, "position {:.3} mm", dp * 1e3);
        prop_assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
    }

    #[test]
    fn fast_fk_matches_k(q in proptest::array::uniform6(-PI..PI)) {
        let r = mico();
        let chain = r.k_chain();
        let a = r.arm.fk(&q);
        let b = r.k_fk(&chain, &q).expect("k fk");
        prop_assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
        prop_assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
    }

    #[test]
    fn jacobian_matches_finite_differences(q in proptest::array::uniform6(-PI..PI)) {
        let r = mico();
        let mut jac = nalgebra::Matrix6xX::zeros(6);
        let t0 = r.arm.fk_jacobian(&q, &mut jac);
        let h = 1e-6;
        for i in 0..6 {
            let mut qh = q;
            qh[i] += h;
            let t1 = r.arm.fk(&qh);
            let v = (t1.translation.vector - t0.translation.vector) / h;
            let w = (t1.rotation * t0.rotation.inverse()).scaled_axis() / h;
            for k in 0..3 {
                prop_assert!((v[k] - jac[(k, i)]).abs() < 1e-5);
                prop_assert!((w[k] - jac[(k + 3, i)]).abs() < 1e-5);
            }
        }
    }

    /// Bounded by the restart count, not the clock: a 50 ms budget timed out on a CI machine
    /// whose two cores ran four jobs (seed 130918).
    #[test]
    fn ik_solutions_reach_their_targets_within_limits(seed in 0u64..1_000_000) {
        let r = mico();
        let mut ik = IkSolver::new(&r.arm, IkOptions { seed, budget: Duration::from_secs(30), ..IkOptions::default() });
        let q_true = ik.random_config();
        let target = r.arm.fk(&q_true);
        let mid = r.arm.mid();
        let q = ik.solve(&target, &mid).expect("reachable by construction");
        prop_assert!(r.arm.within_limits(&q, 0.0), "{q:?}");
        prop_assert!(within_tolerance(&r.arm.fk(&q), &target, 1e-5));
    }
}

#[test]
fn solve_many_returns_distinct_solutions() {
    let r = mico();
    let mut ik = IkSolver::new(
        &r.arm,
        IkOptions {
            // Ample on a loaded machine: each solve takes about 0.1 ms idle.
            budget: Duration::from_secs(2),
            seed: 7,
            ..IkOptions::default()
        },
    );
    let target = r.arm.fk(&[0.4, 2.6, 1.4, 0.8, 1.0, -0.5]);
    let sols = ik.solve_many(&target, &r.arm.mid(), 4, 0.1);
    assert!(
        sols.len() >= 2,
        "a 6-DoF arm has several IK branches; got {}",
        sols.len()
    );
    for (i, a) in sols.iter().enumerate() {
        assert!(within_tolerance(&r.arm.fk(a), &target, 1e-5));
        for b in &sols[..i] {
            assert!(ik.gap(a, b) > 0.1);
        }
    }
}

#[test]
fn unreachable_pose_times_out() {
    let r = mico();
    let mut ik = IkSolver::new(
        &r.arm,
        IkOptions {
            budget: Duration::from_millis(5),
            ..IkOptions::default()
        },
    );
    let far = pose([1.5, 0.0, 0.3], [0.0, 0.0, 0.0, 1.0]);
    assert!(ik.solve(&far, &r.arm.mid()).is_err());
}

#[test]
fn named_configurations_are_within_limits() {
    let r = mico();
    for name in ["Home", "Retract", "Vertical"] {
        let q = r.named(name).expect(name);
        assert!(r.arm.within_limits(&q, 1e-12), "{name}: {q:?}");
    }
    assert!(matches!(r.named("Nope"), Err(RobotError::Value { .. })));
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write");
    p
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("primgrasp-robot-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("mkdir");
    d
}

fn config_text() -> String {
    std::fs::read_to_string(mico_dir().join("robot.toml")).expect("robot.toml")
}

fn with_config(tag: &str, cfg: &str, urdf: Option<&str>) -> Result<Robot, RobotError> {
    let d = scratch(tag);
    let urdf_text = match urdf {
        Some(u) => u.to_string(),
        None => std::fs::read_to_string(mico_dir().join("mico.urdf")).expect("urdf"),
    };
    write(&d, "mico.urdf", &urdf_text);
    let p = write(&d, "robot.toml", cfg);
    Robot::load(&p)
}

#[test]
fn malformed_urdf_is_named() {
    let e = with_config(
        "badxml",
        &config_text(),
        Some("<robot name='x'><link name='a'>"),
    )
    .expect_err("malformed");
    let msg = e.to_string();
    assert!(
        msg.contains("mico.urdf") && msg.contains("malformed URDF"),
        "{msg}"
    );
}

#[test]
fn undefined_parent_link_is_named() {
    let urdf = std::fs::read_to_string(mico_dir().join("mico.urdf"))
        .expect("urdf")
        .replacen(
            "<parent link=\"m1n6s200_link_2\"/>",
            "<parent link=\"m1n6s200_link_99\"/>",
            1,
        );
    let e = with_config("badparent", &config_text(), Some(&urdf)).expect_err("bad parent");
    let msg = e.to_string();
    assert!(
        msg.contains("m1n6s200_link_99") && msg.contains("not defined"),
        "{msg}"
    );
}

#[test]
fn missing_tool_link_is_named() {
    let cfg = config_text().replace(
        "tip_link = \"m1n6s200_end_effector\"",
        "tip_link = \"m1n6s200_tool\"",
    );
    let e = with_config("notip", &cfg, None).expect_err("missing tip");
    let msg = e.to_string();
    assert!(
        msg.contains("robot.tip_link") && msg.contains("m1n6s200_tool"),
        "{msg}"
    );
    assert!(
        msg.contains("m1n6s200_end_effector"),
        "lists the links: {msg}"
    );
}

#[test]
fn unknown_joint_in_config_is_named() {
    let cfg = config_text().replace("\"m1n6s200_joint_3\"", "\"m1n6s200_joint_7\"");
    let e = with_config("nojoint", &cfg, None).expect_err("unknown joint");
    let msg = e.to_string();
    assert!(
        msg.contains("robot.joints[2]") && msg.contains("m1n6s200_joint_7"),
        "{msg}"
    );
    let cfg = config_text().replace("m1n6s200_joint_6 = 1.5", "m1n6s200_joint_9 = 1.5");
    let msg = with_config("noacc", &cfg, None)
        .expect_err("unknown")
        .to_string();
    assert!(
        msg.contains("acceleration_limits.m1n6s200_joint_9"),
        "{msg}"
    );
}

#[test]
fn planning_joints_out_of_order_are_rejected() {
    let cfg = config_text().replace(
        "\"m1n6s200_joint_1\", \"m1n6s200_joint_2\"",
        "\"m1n6s200_joint_2\", \"m1n6s200_joint_1\"",
    );
    let msg = with_config("order", &cfg, None)
        .expect_err("order")
        .to_string();
    assert!(msg.contains("in order"), "{msg}");
}
