//! Computes the self-collision pairs that are never checked, the way MoveIt's setup assistant
//! does (moveit_setup_srdf_plugins, `computeDefaultCollisions`), and rewrites the
//! `[self_collision]` section of a robot.toml with them:
//!
//! - `adjacent`: parent and child links (through links with no collision shape);
//! - `default`: in collision at the default configuration (mid-limits here: q = 0 is outside
//!   the MICO's limits);
//! - `always`: in collision in at least 95 % of random configurations;
//! - `never`: in collision in none of N random configurations (MoveIt's default N = 10,000).
//!
//! Usage: cargo run --release -p primgrasp-world --example self_collision_pairs -- \
//!            robots/mico/robot.toml [N] [seed]
use primgrasp_robot::Robot;
use primgrasp_world::RobotCollider;
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = PathBuf::from(
        args.get(1)
            .map(String::as_str)
            .unwrap_or("robots/mico/robot.toml"),
    );
    let n: usize = args
        .get(2)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(10_000);
    let seed: u64 = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(0);
    let mut robot = Robot::load(&path)?;
    robot.disabled_pairs.clear();
    let collider = RobotCollider::new(&robot);
    let links = collider.links_with_shapes();
    let tree = &robot.tree;

    // Adjacent: nearest ancestor with a shape.
    let has_shape = |i: usize| links.contains(&i);
    let mut reason: BTreeMap<(usize, usize), &str> = BTreeMap::new();
    for &l in &links {
        let mut p = tree.links[l].parent;
        while let Some(pi) = p {
            if has_shape(pi) {
                reason.insert((pi.min(l), pi.max(l)), "adjacent");
                break;
            }
            p = tree.links[pi].parent;
        }
    }
    let mut poses = Vec::new();
    tree.link_poses(&robot.arm.mid(), &mut poses);
    let mut pairs = Vec::new();
    for (i, &a) in links.iter().enumerate() {
        for &b in &links[i + 1..] {
            pairs.push((a, b));
        }
    }
    for &(a, b) in &pairs {
        if !reason.contains_key(&(a, b)) && collider.links_touch(&poses, a, b) {
            reason.insert((a, b), "default");
        }
    }
    let mut hits: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let arm = &robot.arm;
    for _ in 0..n {
        let q: Vec<f64> = (0..arm.dof())
            .map(|i| rng.random_range(arm.lower[i]..=arm.upper[i]))
            .collect();
        tree.link_poses(&q, &mut poses);
        for &(a, b) in &pairs {
            if !reason.contains_key(&(a, b)) && collider.links_touch(&poses, a, b) {
                *hits.entry((a, b)).or_default() += 1;
            }
        }
    }
    for &(a, b) in &pairs {
        if reason.contains_key(&(a, b)) {
            continue;
        }
        let h = hits.get(&(a, b)).copied().unwrap_or(0);
        if h == 0 {
            reason.insert((a, b), "never");
        } else if h as f64 >= 0.95 * n as f64 {
            reason.insert((a, b), "always");
        }
    }
    let checked = pairs.len() - reason.len();
    let mut out = String::from("[self_collision]\n");
    out += &format!(
        "generated_by = \"cargo run --release -p primgrasp-world --example self_collision_pairs -- {} {n} {seed}\"\n",
        path.display()
    );
    out += &format!(
        "# {} link pairs with shapes: {} disabled, {checked} checked. Fingers held as in [robot.held].\n",
        pairs.len(),
        reason.len()
    );
    out += "disabled = [\n";
    for ((a, b), why) in &reason {
        out += &format!(
            "  [\"{}\", \"{}\", \"{why}\"],\n",
            tree.links[*a].name, tree.links[*b].name
        );
    }
    out += "]\n";
    let text = std::fs::read_to_string(&path)?;
    let head = match text.find("[self_collision]") {
        Some(i) => &text[..i],
        None => &text,
    };
    let mut head = head.trim_end().to_string();
    head += "\n\n";
    let tmp = path.with_extension("toml.tmp");
    std::fs::write(&tmp, head + &out)?;
    std::fs::rename(&tmp, &path)?;
    eprintln!(
        "{}: {} pairs disabled, {checked} checked",
        path.display(),
        reason.len()
    );
    for (k, v) in &hits {
        if !reason.contains_key(k) {
            eprintln!(
                "  checked: {} – {} ({v} of {n} samples in contact)",
                tree.links[k.0].name, tree.links[k.1].name
            );
        }
    }
    Ok(())
}
