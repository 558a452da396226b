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
    // The mustard bottle's section is a rounded oblong, 97 × 67 mm (`SOURCES.md`: "rounded box /
    // cylinder-like"): seen across its narrow side it fits a cylinder, seen square to its broad
    // face a box, and either primitive's grasps close across it (the paper's footnote 6 on long
    // narrow boxes).
    let all = [
        ("tomato_soup_can", C, None),
        ("master_chef_can", C, None),
        ("cracker_box", B, None),
        ("sugar_box", B, None),
        ("mustard_bottle", C, Some(B)),
        ("tennis_ball", S, None),
        ("baseball", S, None),
        ("apple", S, None),
        ("mug", C, None),
        ("bowl", C, None),
    ];
    all.iter()
        .filter(|(n, _, _)| dir.join(n).join("textured.obj").is_file())
        .map(|&(name, class, also)| Entry {
            name,
            class,
            also,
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
            elevation: 0.0,
            mass: None,
            rgb: None,
            radius: *r,
        },
        Proto::Cylinder(r, h, _) => ObjectSpec::Cylinder {
            position,
            elevation: 0.0,
            mass: None,
            rgb: None,
            radius: *r,
            height: *h,
            lying: pose.lying,
            yaw_deg,
        },
        Proto::Cup(r, h, handle) => ObjectSpec::Mug {
            position,
            elevation: 0.0,
            mass: None,
            rgb: None,
            radius: *r,
            height: *h,
            handle: *handle,
            yaw_deg: yaw_deg + 90.0,
        },
        Proto::Bowl(r, h) => ObjectSpec::Bowl {
            position,
            elevation: 0.0,
            mass: None,
            rgb: None,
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
                elevation: 0.0,
                mass: None,
                rgb: None,
                size,
                yaw_deg,
            }
        }
        Proto::Mesh(name) => ObjectSpec::Mesh {
            position,
            elevation: 0.0,
            mass: None,
            rgb: None,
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
    /// When the class is right: for each detected grasp with a label the analytic grasps also
    /// have, the distance between the two g_p, m.
    pub grasp_errors: Vec<f64>,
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
                let (got, delta, mut grasp_errors) = classify_view(&spec, noise_seed, params);
                if got.is_none_or(|g| g != e.class) {
                    grasp_errors.clear();
                }
                out.push(Trial {
                    entry: ei,
                    pose,
                    got,
                    delta,
                    grasp_errors,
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
) -> (Option<PrimitiveKind>, f64, Vec<f64>) {
    let none = (None, f64::NAN, Vec::new());
    let Ok(scan) = primgrasp_synth::render(spec, seed) else {
        return none;
    };
    let Ok(scene) = primgrasp_segment::segment(
        &scan.cloud,
        Some(&scan.base_from_camera),
        &Default::default(),
    ) else {
        return none;
    };
    let Some(o) = scene.objects.first() else {
        return none;
    };
    let cam = nalgebra::Point3::from(scan.base_from_camera.translation.vector);
    let Ok(s) = crate::pipeline::analyse_object(o, &cam, params) else {
        return none;
    };
    let g = primgrasp_grasp::Gripper::MICO;
    let detected = primgrasp_grasp::grasps(&s, &g);
    let errors = match scan
        .truth
        .objects
        .first()
        .and_then(|t| analytic_shape(t, &cam))
    {
        Some(truth) => {
            let want = primgrasp_grasp::grasps(&truth, &g);
            detected
                .iter()
                .filter_map(|d| {
                    want.iter()
                        .filter(|w| w.label == d.label)
                        .map(|w| (w.g_p - d.g_p).norm())
                        .min_by(|a, b| a.total_cmp(b))
                })
                .collect()
        }
        None => Vec::new(),
    };
    (Some(s.kind), s.delta, errors)
}

/// The shape the ground truth describes, as the detector would report it had it measured
/// perfectly: for a box, its top face and the end face along its major axis toward the camera.
pub fn analytic_shape(
    t: &primgrasp_synth::ObjectTruth,
    camera: &nalgebra::Point3<f64>,
) -> Option<primgrasp_shape::classify::Shape> {
    use nalgebra::{Point3, Quaternion, UnitQuaternion, Vector3};
    use primgrasp_shape::classify::{Primitive, Protrusion, Shape};
    use primgrasp_shape::fit::{Cylinder, PlanePatch, Sphere};
    let v = t.base_from_object;
    let centre = Point3::new(v[0], v[1], v[2]);
    let rot = UnitQuaternion::from_quaternion(Quaternion::new(v[6], v[3], v[4], v[5]));
    let primitive = match t.primitive.as_str() {
        "sphere" => Primitive::Sphere(Sphere {
            center: centre,
            radius: t.radius?,
        }),
        "cylinder" => {
            let axis = rot * Vector3::z();
            let axis = if axis.z < 0.0 { -axis } else { axis };
            let protrusion = t.handle_direction.map(|h| {
                let h = Vector3::from(h);
                Protrusion {
                    centroid: centre + h * t.radius.unwrap_or(0.0) * 1.5,
                    away: -h,
                    points: 0,
                }
            });
            Primitive::Cylinder {
                cylinder: Cylinder {
                    point: centre,
                    axis,
                    radius: t.radius?,
                },
                centroid: centre,
                middle: centre,
                height: t.height?,
                upright: !t.lying,
                protrusion,
            }
        }
        _ => {
            let size = Vector3::from(t.size?);
            let (ax, ay) = (rot * Vector3::x(), rot * Vector3::y());
            let (v1, v0, l1, l0) = if size.x >= size.y {
                (ax, ay, size.x, size.y)
            } else {
                (ay, ax, size.y, size.x)
            };
            let face = |n: Vector3<f64>, c: Point3<f64>| PlanePatch {
                plane: primgrasp_cloud::geom::Plane {
                    normal: n,
                    d: -n.dot(&c.coords),
                },
                centroid: c,
                inliers: Vec::new(),
            };
            let toward = if v1.dot(&(camera - centre)) >= 0.0 {
                v1
            } else {
                -v1
            };
            let planes = vec![
                face(Vector3::z(), centre + Vector3::z() * size.z / 2.0),
                face(toward, centre + toward * l1 / 2.0),
            ];
            Primitive::Box {
                centroid: centre,
                center: centre,
                v0,
                v1,
                extents: Vector3::new(l0, l1, size.z),
                planes,
            }
        }
    };
    let kind = match primitive {
        Primitive::Sphere(_) => PrimitiveKind::Sphere,
        Primitive::Cylinder { .. } => PrimitiveKind::Cylinder,
        Primitive::Box { .. } => PrimitiveKind::Box,
    };
    Some(Shape {
        kind,
        delta: f64::NAN,
        table_one: kind,
        primitive,
        scores: [None; 3],
        cylinder_fit: None,
    })
}

/// Mean and median g_p error (m) and the number of matched grasps, by primitive of the truth.
pub fn grasp_error_summary(entries: &[Entry], trials: &[Trial]) -> String {
    use std::fmt::Write;
    let mut s = String::from("| primitive | matched grasps | mean g_p error (mm) | median (mm) |\n|---|---:|---:|---:|\n");
    let mut all = Vec::new();
    for k in [S, C, B] {
        let mut e: Vec<f64> = trials
            .iter()
            .filter(|t| entries[t.entry].class == k)
            .flat_map(|t| t.grasp_errors.iter().copied())
            .collect();
        all.extend_from_slice(&e);
        if e.is_empty() {
            continue;
        }
        e.sort_by(|a, b| a.total_cmp(b));
        let _ = writeln!(
            s,
            "| {} | {} | {:.1} | {:.1} |",
            k.name(),
            e.len(),
            1e3 * e.iter().sum::<f64>() / e.len() as f64,
            1e3 * e[e.len() / 2]
        );
    }
    all.sort_by(|a, b| a.total_cmp(b));
    if !all.is_empty() {
        let _ = writeln!(
            s,
            "| **all** | {} | **{:.1}** | {:.1} |",
            all.len(),
            1e3 * all.iter().sum::<f64>() / all.len() as f64,
            1e3 * all[all.len() / 2]
        );
    }
    s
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
