//! The synthetic test set of `primgrasp eval primitives`: 30 household objects sized like the
//! paper's (Fig. 1, Table V), built from primitives, in the paper's pose configurations (yaw 0°,
//! 45°, −45°, 90°), upright and lying where the object can lie. When `../shared/data/meshes` is
//! present, the ten YCB meshes join the set.

use primgrasp_shape::variation::PrimitiveKind;
use primgrasp_synth::ObjectSpec;
use std::path::{Path, PathBuf};

/// How an entry is built.
#[derive(Debug, Clone)]
pub enum Proto {
    /// A sphere of this radius.
    Sphere(f64),
    /// A solid cylinder: radius, height; whether it may also lie on its side.
    Cylinder(f64, f64, bool),
    /// A cup-like open shell (glass, tape roll) or mug: radius, height, handle.
    Cup(f64, f64, bool),
    /// A bowl: rim radius, height.
    Bowl(f64, f64),
    /// A box standing on its `[x, y, z]`; whether it may also lie on its largest face.
    Box([f64; 3], bool),
    /// A YCB mesh from `../shared/data/meshes/<name>/textured.obj`.
    Mesh(&'static str),
}

/// One test object.
#[derive(Debug, Clone)]
pub struct Entry {
    /// Name, after the paper's Table V.
    pub name: &'static str,
    /// The correct primitive.
    pub class: PrimitiveKind,
    /// A second primitive that also counts as correct (the paper's footnote 6: long, narrow
    /// box-like objects are represented equally well by a cylinder).
    pub also: Option<PrimitiveKind>,
    /// How to build it.
    pub proto: Proto,
}

use PrimitiveKind::{Box as B, Cylinder as C, Sphere as S};

/// The 30 primitive-built objects.
pub fn catalogue() -> Vec<Entry> {
    let e = |name, class, also, proto| Entry {
        name,
        class,
        also,
        proto,
    };
    vec![
        e(
            "Al. foil box",
            B,
            Some(C),
            Proto::Box([0.30, 0.05, 0.05], false),
        ),
        e("Apple (green)", S, None, Proto::Sphere(0.037)),
        e("Apple (red)", S, None, Proto::Sphere(0.040)),
        e(
            "Band-aid box",
            B,
            None,
            Proto::Box([0.09, 0.06, 0.04], true),
        ),
        e("Cereals box", B, None, Proto::Box([0.19, 0.07, 0.27], true)),
        e("Ceramic bowl", C, None, Proto::Bowl(0.08, 0.06)),
        e(
            "Chocolate bar",
            B,
            Some(C),
            Proto::Box([0.16, 0.035, 0.02], false),
        ),
        e(
            "Chocolate box",
            B,
            None,
            Proto::Box([0.13, 0.09, 0.05], true),
        ),
        e("Coffeemate", C, None, Proto::Cylinder(0.045, 0.16, true)),
        e("Cookies box", B, None, Proto::Box([0.20, 0.06, 0.15], true)),
        e("Flashlight", C, None, Proto::Cylinder(0.02, 0.18, true)),
        e("Glass1", C, None, Proto::Cup(0.035, 0.12, false)),
        e("Glass2", C, None, Proto::Cup(0.04, 0.14, false)),
        e("Hairbrush1", C, None, Proto::Cylinder(0.02, 0.20, true)),
        e("Hairbrush2", C, None, Proto::Cylinder(0.025, 0.22, true)),
        e("Mug1", C, None, Proto::Cup(0.04, 0.10, true)),
        e("Mug2", C, None, Proto::Cup(0.045, 0.09, true)),
        e("Mustard", C, None, Proto::Cylinder(0.03, 0.19, true)),
        e("Orange", S, None, Proto::Sphere(0.04)),
        e("Plastic bowl", C, None, Proto::Bowl(0.07, 0.05)),
        e("Pringles can", C, None, Proto::Cylinder(0.037, 0.23, true)),
        e("Ritz box", B, None, Proto::Box([0.20, 0.05, 0.10], true)),
        e("Soap", B, None, Proto::Box([0.09, 0.06, 0.035], false)),
        e("Soup can", C, None, Proto::Cylinder(0.033, 0.10, true)),
        e("Tape", C, None, Proto::Cup(0.05, 0.05, false)),
        e("Tennis ball", S, None, Proto::Sphere(0.033)),
        e(
            "Toothpaste",
            B,
            Some(C),
            Proto::Box([0.19, 0.04, 0.04], false),
        ),
        e("Travel mug1", C, None, Proto::Cylinder(0.04, 0.18, true)),
        e("Travel mug2", C, None, Proto::Cup(0.04, 0.17, true)),
        e("Wafers box", B, None, Proto::Box([0.14, 0.06, 0.04], true)),
    ]
}

/// The YCB meshes in `dir` (`../shared/data/meshes`), with their primitive class.
pub fn mesh_catalogue(dir: &Path) -> Vec<Entry> {
    let all = [
        ("tomato_soup_can", C),
        ("master_chef_can", C),
        ("cracker_box", B),
        ("sugar_box", B),
        ("mustard_bottle", C),
        ("tennis_ball", S),
        ("baseball", S),
        ("apple", S),
        ("mug", C),
        ("bowl", C),
    ];
    all.iter()
        .filter(|(n, _)| dir.join(n).join("textured.obj").is_file())
        .map(|&(name, class)| Entry {
            name,
            class,
            also: None,
            proto: Proto::Mesh(name),
        })
        .collect()
}

/// One pose configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Yaw offset, degrees (0, 45, −45, 90).
    pub yaw_deg: f64,
    /// Lying rather than upright.
    pub lying: bool,
}

/// The paper's pose configurations for an entry: four yaws, upright and (where it can) lying;
/// one configuration for rotationally symmetric objects that cannot lie (spheres, bowls).
pub fn poses(e: &Entry) -> Vec<Pose> {
    let yaws = [0.0, 45.0, -45.0, 90.0];
    let (symmetric, can_lie) = match &e.proto {
        Proto::Sphere(_) | Proto::Bowl(..) => (true, false),
        Proto::Cylinder(_, _, l) => (false, *l),
        Proto::Box(_, l) => (false, *l),
        Proto::Cup(..) | Proto::Mesh(_) => (false, false),
    };
    if symmetric {
        return vec![Pose {
            yaw_deg: 0.0,
            lying: false,
        }];
    }
    let mut v: Vec<Pose> = yaws
        .iter()
        .map(|&y| Pose {
            yaw_deg: y,
            lying: false,
        })
        .collect();
    if can_lie {
        v.extend(yaws.iter().map(|&y| Pose {
            yaw_deg: y,
            lying: true,
        }));
    }
    v
}

/// The object spec of an entry in a pose at `position` on the table; `mesh_dir` for meshes.
pub fn object(e: &Entry, pose: Pose, position: [f64; 2], mesh_dir: &Path) -> ObjectSpec {
    let yaw_deg = pose.yaw_deg;
    match &e.proto {
        Proto::Sphere(r) => ObjectSpec::Sphere {
            position,
            radius: *r,
        },
        Proto::Cylinder(r, h, _) => ObjectSpec::Cylinder {
            position,
            radius: *r,
            height: *h,
            lying: pose.lying,
            yaw_deg,
        },
        Proto::Cup(r, h, handle) => ObjectSpec::Mug {
            position,
            radius: *r,
            height: *h,
            handle: *handle,
            yaw_deg: yaw_deg + 90.0,
        },
        Proto::Bowl(r, h) => ObjectSpec::Bowl {
            position,
            radius: *r,
            height: *h,
        },
        Proto::Box(s, _) => {
            let size = if pose.lying {
                let mut d = *s;
                d.sort_by(|a, b| b.total_cmp(a));
                d // largest face down: x ≥ y ≥ z
            } else {
                *s
            };
            ObjectSpec::Box {
                position,
                size,
                yaw_deg,
            }
        }
        Proto::Mesh(name) => ObjectSpec::Mesh {
            position,
            path: PathBuf::from(mesh_dir).join(name).join("textured.obj"),
            scale: 1.0,
            yaw_deg,
            class: e.class.name().to_string(),
        },
    }
}

/// Whether `got` is a correct answer for `e`.
pub fn correct(e: &Entry, got: PrimitiveKind) -> bool {
    got == e.class || e.also == Some(got)
}

/// One evaluated view.
#[derive(Debug, Clone)]
pub struct Trial {
    /// Catalogue index.
    pub entry: usize,
    /// The pose configuration.
    pub pose: Pose,
    /// What the classifier said (None: not segmented or unclassifiable).
    pub got: Option<PrimitiveKind>,
    /// Δ.
    pub delta: f64,
}

/// Renders, segments and classifies every entry in every pose, `runs` times with different
/// noise seeds and a ±2 cm jitter of the position; deterministic in `seed`.
pub fn run_primitives(
    entries: &[Entry],
    runs: usize,
    seed: u64,
    params: &primgrasp_shape::classify::ShapeParams,
    mesh_dir: &Path,
    mut progress: impl FnMut(usize, usize),
) -> Vec<Trial> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let total: usize = entries.iter().map(|e| poses(e).len() * runs).sum();
    let mut out = Vec::with_capacity(total);
    for (ei, e) in entries.iter().enumerate() {
        for pose in poses(e) {
            for _ in 0..runs {
                let jitter = [rng.random_range(-0.02..0.02), rng.random_range(-0.02..0.02)];
                let noise_seed: u64 = rng.random();
                let spec = primgrasp_synth::SceneSpec {
                    objects: vec![object(e, pose, [0.45 + jitter[0], jitter[1]], mesh_dir)],
                    ..Default::default()
                };
                let (got, delta) = classify_view(&spec, noise_seed, params);
                out.push(Trial {
                    entry: ei,
                    pose,
                    got,
                    delta,
                });
                progress(out.len(), total);
            }
        }
    }
    out
}

fn classify_view(
    spec: &primgrasp_synth::SceneSpec,
    seed: u64,
    params: &primgrasp_shape::classify::ShapeParams,
) -> (Option<PrimitiveKind>, f64) {
    let Ok(scan) = primgrasp_synth::render(spec, seed) else {
        return (None, f64::NAN);
    };
    let Ok(scene) = primgrasp_segment::segment(
        &scan.cloud,
        Some(&scan.base_from_camera),
        &Default::default(),
    ) else {
        return (None, f64::NAN);
    };
    let Some(o) = scene.objects.first() else {
        return (None, f64::NAN);
    };
    let cam = nalgebra::Point3::from(scan.base_from_camera.translation.vector);
    match primgrasp_shape::classify::analyse(&o.points, &o.voxels, &cam, params) {
        Ok(s) => (Some(s.kind), s.delta),
        Err(_) => (None, f64::NAN),
    }
}

/// The Table V-like report and the overall accuracy.
pub fn table_v(entries: &[Entry], trials: &[Trial]) -> (String, f64) {
    use std::fmt::Write;
    let mut s = String::from("| object | #runs | #cylinder | #sphere | #box | % correct |\n|---|---:|---:|---:|---:|---:|\n");
    let (mut ok_all, mut n_all) = (0, 0);
    for (ei, e) in entries.iter().enumerate() {
        let t: Vec<&Trial> = trials.iter().filter(|t| t.entry == ei).collect();
        if t.is_empty() {
            continue;
        }
        let count = |k| t.iter().filter(|t| t.got == Some(k)).count();
        let ok = t
            .iter()
            .filter(|t| t.got.is_some_and(|g| correct(e, g)))
            .count();
        ok_all += ok;
        n_all += t.len();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.0} |",
            e.name,
            t.len(),
            count(C),
            count(S),
            count(B),
            100.0 * ok as f64 / t.len() as f64
        );
    }
    let acc = 100.0 * ok_all as f64 / n_all.max(1) as f64;
    let _ = writeln!(s, "| **overall** | {n_all} | | | | **{acc:.1}** |");
    (s, acc)
}
