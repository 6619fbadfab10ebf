//! Scene files (TOML): where the robots, obstacles, objects and targets of a task are (the
//! paper's Figure 11), checked before anything moves.
//!
//! # Frames and units
//! The file speaks millimetres, grams and degrees; [`Scene`] keeps them as read, and every
//! quantity handed to the planner or the plant is SI ([`Scene::obstacles_in_base`],
//! [`Scene::to_base_xy_m`]). The world frame has X and Y horizontal and **Z down, along
//! gravity**, as the hanging robot's base frame has (docs/tasks.md). A robot's base frame is
//! the world frame turned by `yaw_deg` about Z and moved to `base_mm`:
//! `p_base = Rz(−yaw)·(p_world − base)`.
//!
//! # What is refused, and why
//! [`Scene::parse`] refuses a file that is not TOML, an unknown key (with its line), a value
//! out of its range ([`SceneError::BadValue`]: the key, the value, the limit).
//! [`Scene::validate`] then refuses a scene that cannot be used: an object heavier than the
//! model carries ([`smarod_cosserat::MAX_LOAD_KG`]), a pick or target point off every robot's
//! workspace ([`plan::reach_m`] with the object's mass), robot bases that overlap, a target
//! naming an object the scene does not have.
//!
//! ```
//! use smarod_jobs::scene::Scene;
//! let s = Scene::parse(r#"
//! [[robots]]
//! name = "a"
//! simulator = { seed = 3 }
//! [[objects]]
//! name = "ball"
//! mass_g = 10
//! radius_mm = 8
//! at_mm = [-40, 0]
//! [[targets]]
//! object = "ball"
//! at_mm = [40, 0]
//! "#).unwrap();
//! s.validate(&smarod_cosserat::Robot::paper()).unwrap();
//! assert_eq!(s.robots[0].simulator.as_ref().unwrap().seed, Some(3));
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;
use smarod_controller::plan::{self, BodyModel, Obstacle, PlanOptions};
use smarod_cosserat::{Gravity, MAX_LOAD_KG, Robot};

/// The disks' radius when a robot does not give one, mm (the paper robot's tendons pass at
/// 8 mm from the backbone; its disks reach 10 mm).
pub const DEFAULT_DISK_RADIUS_MM: f64 = 10.0;

/// The clearance a plan keeps from every obstacle beyond the disks when a robot does not give
/// one, mm.
pub const DEFAULT_MARGIN_MM: f64 = 2.0;

/// The pretension the workspace checks assume, N (the tension loop's default).
pub const CHECK_PRETENSION_N: f64 = 0.5;

/// Largest magnitude of any coordinate in a scene, mm (10 m: a typo, not a rig).
pub const MAX_COORD_MM: f64 = 10_000.0;

/// Why a scene file cannot be used. Each variant names the key or the thing, the value and
/// the limit; the message is one line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// The file cannot be read.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The system's reason.
        message: String,
    },
    /// Not TOML, or a key the format does not have, or a value of the wrong type.
    #[error("line {line}: {message}")]
    Parse {
        /// Line of the problem (1-based).
        line: usize,
        /// The parser's reason, on one line.
        message: String,
    },
    /// A value out of its range.
    #[error("{key} = {value}: {limit}")]
    BadValue {
        /// The key, with the table's index (`obstacles[1].radius_mm`).
        key: String,
        /// The value as read.
        value: String,
        /// The rule it breaks.
        limit: String,
    },
    /// An object heavier than the robot can carry.
    #[error(
        "object '{object}' weighs {mass_g} g: more than the {limit_g} g the robot can carry (the model's load limit)"
    )]
    TooHeavy {
        /// The object.
        object: String,
        /// Its mass, g.
        mass_g: f64,
        /// The limit, g.
        limit_g: f64,
    },
    /// A pick or target point no robot reaches.
    #[error(
        "{what} at ({:.1}, {:.1}) mm is off the workspace: {radius_mm:.1} mm from robot '{robot}''s axis, its reach there with {mass_g} g is {reach_mm:.1} mm",
        at_mm[0], at_mm[1]
    )]
    OffWorkspace {
        /// `object 'ball'` or `target of 'ball'`.
        what: String,
        /// The point, world mm.
        at_mm: [f64; 2],
        /// The robot nearest to reaching it.
        robot: String,
        /// Its distance from that robot's axis, mm.
        radius_mm: f64,
        /// That robot's reach in its direction, carrying the object, mm.
        reach_mm: f64,
        /// The object's mass, g.
        mass_g: f64,
    },
    /// Two robots whose bases overlap.
    #[error(
        "robots '{a}' and '{b}' overlap: their bases are {distance_mm:.1} mm apart, at least {min_mm:.1} mm (their disks' radii) are needed"
    )]
    Overlap {
        /// One robot.
        a: String,
        /// The other.
        b: String,
        /// Distance of the bases, mm.
        distance_mm: f64,
        /// Sum of their disk radii, mm.
        min_mm: f64,
    },
    /// A target naming an object the scene does not have.
    #[error("targets[{index}].object = \"{name}\": no such object (the scene has: {known})")]
    UnknownObject {
        /// The target's index.
        index: usize,
        /// The name it gives.
        name: String,
        /// The objects there are.
        known: String,
    },
}

/// One robot of a scene.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneRobot {
    /// Its name (unique in the scene).
    pub name: String,
    /// Centre of its base disk, world frame, mm.
    #[serde(default)]
    pub base_mm: [f64; 3],
    /// Turn of its base frame about the world's Z, degrees (tendon 1 points along the
    /// world's X turned by this).
    #[serde(default)]
    pub yaw_deg: f64,
    /// Radius of its disks, mm (the body the planner inflates the backbone by).
    #[serde(default = "default_disk_radius_mm")]
    pub disk_radius_mm: f64,
    /// Clearance its plans keep from every obstacle beyond the disks, mm.
    #[serde(default = "default_margin_mm")]
    pub margin_mm: f64,
    /// The simulated plant stands in for it.
    pub simulator: Option<SimulatorSource>,
    /// An identified robot file (`smarod identify --write`, relative to the scene file): the
    /// task's model of this robot, which then is not identified again (it has no tip tracker
    /// on a port).
    pub robot_file: Option<PathBuf>,
    /// The serial port of the real robot.
    pub port: Option<String>,
}

fn default_disk_radius_mm() -> f64 {
    DEFAULT_DISK_RADIUS_MM
}

fn default_margin_mm() -> f64 {
    DEFAULT_MARGIN_MM
}

/// The simulated plant of a robot.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulatorSource {
    /// The plant's TOML (relative to the scene file); the default plant without it.
    pub plant_config: Option<PathBuf>,
    /// The plant's noise seed (a command's `--seed` overrides it); 0 without it.
    pub seed: Option<u64>,
}

/// Where a robot comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceKind {
    /// The simulated plant.
    Simulator,
    /// A serial port.
    Port,
}

impl SceneRobot {
    /// Which of `simulator`, `port` it gives (exactly one, checked by [`Scene::parse`]).
    pub fn source(&self) -> SourceKind {
        if self.port.is_some() {
            SourceKind::Port
        } else {
            SourceKind::Simulator
        }
    }

    /// The body model of its plans, SI.
    pub fn body(&self) -> BodyModel {
        BodyModel::new(self.disk_radius_mm * 1e-3, self.margin_mm * 1e-3)
    }
}

/// An obstacle as the file gives it (world frame, mm), `kind = "box" | "cylinder" | "plane"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum SceneObstacle {
    /// An axis-aligned box (world axes) between two corners.
    Box {
        /// Its name (in reports and refusals).
        name: String,
        /// Corner with the smallest coordinates, mm.
        min_mm: [f64; 3],
        /// Corner with the largest coordinates, mm.
        max_mm: [f64; 3],
    },
    /// A solid cylinder with flat caps, its axis from `a_mm` to `b_mm`.
    Cylinder {
        /// Its name.
        name: String,
        /// Centre of one cap, mm.
        a_mm: [f64; 3],
        /// Centre of the other cap, mm.
        b_mm: [f64; 3],
        /// Radius, mm.
        radius_mm: f64,
    },
    /// The half-space behind a plane (the normal points into free space).
    Plane {
        /// Its name.
        name: String,
        /// A point on the plane, mm.
        point_mm: [f64; 3],
        /// Normal toward free space (any length but zero).
        normal: [f64; 3],
    },
}

impl SceneObstacle {
    /// Its name.
    pub fn name(&self) -> &str {
        match self {
            SceneObstacle::Box { name, .. }
            | SceneObstacle::Cylinder { name, .. }
            | SceneObstacle::Plane { name, .. } => name,
        }
    }
}

/// An object to move.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneObject {
    /// Its name (unique; targets name it).
    pub name: String,
    /// Its mass, g.
    pub mass_g: f64,
    /// Its radius, mm (a ball under the cup).
    pub radius_mm: f64,
    /// Where it lies: world X, Y, mm (the cup meets it on the workspace surface there).
    pub at_mm: [f64; 2],
}

/// Where an object must end.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneTarget {
    /// The object's name.
    pub object: String,
    /// Where it must end: world X, Y, mm.
    pub at_mm: [f64; 2],
}

/// A whole scene, as read (mm, g, degrees).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// A name for reports.
    #[serde(default)]
    pub name: String,
    /// The robots (at least one).
    pub robots: Vec<SceneRobot>,
    /// The obstacles, world frame.
    #[serde(default)]
    pub obstacles: Vec<SceneObstacle>,
    /// The objects.
    #[serde(default)]
    pub objects: Vec<SceneObject>,
    /// The targets.
    #[serde(default)]
    pub targets: Vec<SceneTarget>,
    /// The folder relative paths in the file are taken from (the file's own folder).
    #[serde(skip)]
    pub folder: PathBuf,
}

fn bad(key: String, value: impl std::fmt::Display, limit: impl Into<String>) -> SceneError {
    SceneError::BadValue {
        key,
        value: value.to_string(),
        limit: limit.into(),
    }
}

fn list(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| crate::num(*x)).collect();
    format!("[{}]", parts.join(", "))
}

/// Every coordinate finite and within [`MAX_COORD_MM`].
fn coords(key: String, v: &[f64]) -> Result<(), SceneError> {
    if v.iter().all(|x| x.is_finite() && x.abs() <= MAX_COORD_MM) {
        Ok(())
    } else {
        Err(bad(
            key,
            list(v),
            format!("every coordinate must be finite and within ±{MAX_COORD_MM} mm"),
        ))
    }
}

fn range(key: String, v: f64, lo: f64, hi: f64, unit: &str) -> Result<(), SceneError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(bad(
            key,
            crate::num(v),
            format!("must be within {lo}..={hi} {unit}"),
        ))
    }
}

fn positive(key: String, v: f64, hi: f64, unit: &str) -> Result<(), SceneError> {
    if v.is_finite() && v > 0.0 && v <= hi {
        Ok(())
    } else {
        Err(bad(
            key,
            crate::num(v),
            format!("must be within 0 (exclusive)..={hi} {unit}"),
        ))
    }
}

fn name(key: String, n: &str, seen: &mut Vec<String>) -> Result<(), SceneError> {
    if n.trim().is_empty() {
        return Err(bad(key, "\"\"", "a name must not be empty"));
    }
    if seen.iter().any(|s| s == n) {
        return Err(bad(key, format!("\"{n}\""), "the name is used twice"));
    }
    seen.push(n.to_string());
    Ok(())
}

impl Scene {
    /// Reads a scene file; relative paths in it are taken from its folder.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let mut s = Self::parse(&text)?;
        s.folder = path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        Ok(s)
    }

    /// Parses a scene's text and checks every value's range (not yet the workspace: that
    /// needs a model, [`Scene::validate`]).
    pub fn parse(text: &str) -> Result<Self, SceneError> {
        let s: Scene = toml::from_str(text).map_err(|e: toml::de::Error| {
            let line = e
                .span()
                .and_then(|sp| text.get(..sp.start))
                .map_or(1, |t| t.matches('\n').count() + 1);
            SceneError::Parse {
                line,
                message: e.message().trim().replace('\n', " "),
            }
        })?;
        s.check_values()?;
        Ok(s)
    }

    fn check_values(&self) -> Result<(), SceneError> {
        if self.robots.is_empty() {
            return Err(bad(
                "robots".into(),
                "[]",
                "a scene needs at least one [[robots]]",
            ));
        }
        let mut names = Vec::new();
        for (i, r) in self.robots.iter().enumerate() {
            let k = |f: &str| format!("robots[{i}].{f}");
            name(k("name"), &r.name, &mut names)?;
            coords(k("base_mm"), &r.base_mm)?;
            range(k("yaw_deg"), r.yaw_deg, -360.0, 360.0, "degrees")?;
            positive(k("disk_radius_mm"), r.disk_radius_mm, 100.0, "mm")?;
            range(k("margin_mm"), r.margin_mm, 0.0, 100.0, "mm")?;
            if r.simulator.is_some() == r.port.is_some() {
                let given = usize::from(r.simulator.is_some()) + usize::from(r.port.is_some());
                return Err(bad(
                    k("simulator/port"),
                    format!("{given} given"),
                    "give exactly one of simulator, port (robot_file, the identified robot, \
                     goes with either)",
                ));
            }
        }
        let mut names = Vec::new();
        for (i, o) in self.obstacles.iter().enumerate() {
            let k = |f: &str| format!("obstacles[{i}].{f}");
            name(k("name"), o.name(), &mut names)?;
            match o {
                SceneObstacle::Box { min_mm, max_mm, .. } => {
                    coords(k("min_mm"), min_mm)?;
                    coords(k("max_mm"), max_mm)?;
                    if (0..3).any(|a| max_mm[a] <= min_mm[a]) {
                        return Err(bad(
                            k("max_mm"),
                            list(max_mm),
                            format!("must exceed min_mm {} on every axis", list(min_mm)),
                        ));
                    }
                }
                SceneObstacle::Cylinder {
                    a_mm,
                    b_mm,
                    radius_mm,
                    ..
                } => {
                    coords(k("a_mm"), a_mm)?;
                    coords(k("b_mm"), b_mm)?;
                    positive(k("radius_mm"), *radius_mm, MAX_COORD_MM, "mm")?;
                    let len = (0..3).map(|a| (b_mm[a] - a_mm[a]).powi(2)).sum::<f64>();
                    if len.sqrt() < 1e-3 {
                        return Err(bad(
                            k("b_mm"),
                            list(b_mm),
                            "must differ from a_mm (a cylinder of zero length)",
                        ));
                    }
                }
                SceneObstacle::Plane {
                    point_mm, normal, ..
                } => {
                    coords(k("point_mm"), point_mm)?;
                    coords(k("normal"), normal)?;
                    if normal.iter().map(|x| x * x).sum::<f64>().sqrt() < 1e-9 {
                        return Err(bad(k("normal"), list(normal), "must not be zero"));
                    }
                }
            }
        }
        let mut names = Vec::new();
        for (i, o) in self.objects.iter().enumerate() {
            let k = |f: &str| format!("objects[{i}].{f}");
            name(k("name"), &o.name, &mut names)?;
            if !(o.mass_g.is_finite() && o.mass_g >= 0.0) {
                return Err(bad(
                    k("mass_g"),
                    crate::num(o.mass_g),
                    "must be finite and >= 0 g",
                ));
            }
            positive(k("radius_mm"), o.radius_mm, 100.0, "mm")?;
            coords(k("at_mm"), &o.at_mm)?;
        }
        for (i, t) in self.targets.iter().enumerate() {
            coords(format!("targets[{i}].at_mm"), &t.at_mm)?;
            if self.targets[..i].iter().any(|u| u.object == t.object) {
                return Err(bad(
                    format!("targets[{i}].object"),
                    format!("\"{}\"", t.object),
                    "the object has a target already",
                ));
            }
        }
        Ok(())
    }

    /// Checks the scene against the controller's `model` of every robot before anything
    /// moves: objects within the load limit, targets naming known objects, bases apart, every
    /// pick and target point on some robot's workspace while carrying the object.
    pub fn validate(&self, model: &Robot) -> Result<(), SceneError> {
        // A scene built in code (its fields are public) gets the file's checks too.
        self.check_values()?;
        let limit_g = MAX_LOAD_KG * 1e3;
        for o in &self.objects {
            if o.mass_g > limit_g {
                return Err(SceneError::TooHeavy {
                    object: o.name.clone(),
                    mass_g: o.mass_g,
                    limit_g,
                });
            }
        }
        for (index, t) in self.targets.iter().enumerate() {
            if self.object(&t.object).is_none() {
                let known: Vec<&str> = self.objects.iter().map(|o| o.name.as_str()).collect();
                return Err(SceneError::UnknownObject {
                    index,
                    name: t.object.clone(),
                    known: if known.is_empty() {
                        "none".into()
                    } else {
                        known.join(", ")
                    },
                });
            }
        }
        for (i, a) in self.robots.iter().enumerate() {
            for b in &self.robots[i + 1..] {
                let d = (0..3)
                    .map(|k| (a.base_mm[k] - b.base_mm[k]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let min_mm = a.disk_radius_mm + b.disk_radius_mm;
                if d < min_mm {
                    return Err(SceneError::Overlap {
                        a: a.name.clone(),
                        b: b.name.clone(),
                        distance_mm: d,
                        min_mm,
                    });
                }
            }
        }
        for o in &self.objects {
            self.check_reach(model, format!("object '{}'", o.name), o.at_mm, o.mass_g)?;
        }
        for t in &self.targets {
            let mass_g = self.object(&t.object).map_or(0.0, |o| o.mass_g);
            self.check_reach(model, format!("target of '{}'", t.object), t.at_mm, mass_g)?;
        }
        Ok(())
    }

    /// The object of this name.
    pub fn object(&self, name: &str) -> Option<&SceneObject> {
        self.objects.iter().find(|o| o.name == name)
    }

    /// The target of the object of this name.
    pub fn target_of(&self, object: &str) -> Option<&SceneTarget> {
        self.targets.iter().find(|t| t.object == object)
    }

    /// A world XY point (mm) in robot `robot`'s base frame, m.
    pub fn to_base_xy_m(&self, robot: usize, at_mm: [f64; 2]) -> [f64; 2] {
        let p = self.to_base_m(robot, [at_mm[0], at_mm[1], 0.0]);
        [p[0], p[1]]
    }

    /// A world point (mm) in robot `robot`'s base frame, m.
    ///
    /// # Panics
    /// When `robot` is not an index of [`Scene::robots`] (as a slice index does).
    pub fn to_base_m(&self, robot: usize, p_mm: [f64; 3]) -> [f64; 3] {
        let r = &self.robots[robot];
        let (s, c) = r.yaw_deg.to_radians().sin_cos();
        let d = [
            p_mm[0] - r.base_mm[0],
            p_mm[1] - r.base_mm[1],
            p_mm[2] - r.base_mm[2],
        ];
        // Rz(−yaw)·d.
        [
            (c * d[0] + s * d[1]) * 1e-3,
            (-s * d[0] + c * d[1]) * 1e-3,
            d[2] * 1e-3,
        ]
    }

    /// A direction (unitless) of the world in robot `robot`'s base frame.
    fn dir_to_base(&self, robot: usize, v: [f64; 3]) -> [f64; 3] {
        let (s, c) = self.robots[robot].yaw_deg.to_radians().sin_cos();
        [c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]]
    }

    /// A base-frame point of robot `robot` (m) in the world, mm.
    ///
    /// # Panics
    /// When `robot` is not an index of [`Scene::robots`].
    pub fn to_world_mm(&self, robot: usize, p_m: [f64; 3]) -> [f64; 3] {
        let r = &self.robots[robot];
        let (s, c) = r.yaw_deg.to_radians().sin_cos();
        let d = p_m.map(|x| x * 1e3);
        [
            r.base_mm[0] + c * d[0] - s * d[1],
            r.base_mm[1] + s * d[0] + c * d[1],
            r.base_mm[2] + d[2],
        ]
    }

    /// The obstacles in robot `robot`'s base frame, SI. A box stays a box only when the
    /// robot's yaw is a multiple of 90°; otherwise it is refused (the planner's boxes are
    /// axis-aligned), naming the box. Panics when `robot` is not an index of
    /// [`Scene::robots`].
    pub fn obstacles_in_base(&self, robot: usize) -> Result<Vec<Obstacle>, SceneError> {
        let yaw = self.robots[robot].yaw_deg;
        let quarter = (yaw / 90.0).round();
        let axis_aligned = (yaw - 90.0 * quarter).abs() < 1e-9;
        let mut out = Vec::with_capacity(self.obstacles.len());
        for (i, o) in self.obstacles.iter().enumerate() {
            let ob = match o {
                SceneObstacle::Box {
                    name,
                    min_mm,
                    max_mm,
                } => {
                    if !axis_aligned {
                        return Err(bad(
                            format!("robots[{robot}].yaw_deg"),
                            crate::num(yaw),
                            format!(
                                "obstacles[{i}] '{name}' is a box, and boxes are axis-aligned: a robot among boxes must turn by a multiple of 90 degrees (use a cylinder or planes)"
                            ),
                        ));
                    }
                    let a = self.to_base_m(robot, *min_mm);
                    let b = self.to_base_m(robot, *max_mm);
                    Obstacle::cuboid(
                        name,
                        [a[0].min(b[0]), a[1].min(b[1]), a[2].min(b[2])],
                        [a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2])],
                    )
                }
                SceneObstacle::Cylinder {
                    name,
                    a_mm,
                    b_mm,
                    radius_mm,
                } => Obstacle::cylinder(
                    name,
                    self.to_base_m(robot, *a_mm),
                    self.to_base_m(robot, *b_mm),
                    radius_mm * 1e-3,
                ),
                SceneObstacle::Plane {
                    name,
                    point_mm,
                    normal,
                } => Obstacle::half_space(
                    name,
                    self.to_base_m(robot, *point_mm),
                    self.dir_to_base(robot, *normal),
                ),
            };
            out.push(ob);
        }
        Ok(out)
    }

    /// The planner's options for robot `robot` carrying `load_g`, the hanging robot, the
    /// tension loop's pretension. Panics when `robot` is not an index of [`Scene::robots`].
    pub fn plan_options(&self, robot: usize, load_g: f64) -> PlanOptions {
        let mut o = PlanOptions::new(self.robots[robot].body());
        o.load_kg = (load_g * 1e-3).clamp(0.0, MAX_LOAD_KG);
        o.gravity = Gravity::HANGING;
        o.pretension_n = CHECK_PRETENSION_N;
        o
    }

    /// Robot `robot`'s reach toward the world point `at_mm` carrying `mass_g`, and the
    /// point's distance from its axis, mm.
    pub fn reach_mm(
        &self,
        model: &Robot,
        robot: usize,
        at_mm: [f64; 2],
        mass_g: f64,
    ) -> (f64, f64) {
        let p = self.to_base_xy_m(robot, at_mm);
        let options = self.plan_options(robot, mass_g);
        let reach = plan::reach_m(model, p[1].atan2(p[0]), &options);
        (reach * 1e3, p[0].hypot(p[1]) * 1e3)
    }

    fn check_reach(
        &self,
        model: &Robot,
        what: String,
        at_mm: [f64; 2],
        mass_g: f64,
    ) -> Result<(), SceneError> {
        let mut worst: Option<(f64, usize, f64, f64)> = None;
        for i in 0..self.robots.len() {
            let (reach_mm, radius_mm) = self.reach_mm(model, i, at_mm, mass_g);
            let short = radius_mm - reach_mm;
            if short <= 0.0 {
                return Ok(());
            }
            if worst.is_none_or(|(s, ..)| short < s) {
                worst = Some((short, i, radius_mm, reach_mm));
            }
        }
        let Some((_, i, radius_mm, reach_mm)) = worst else {
            return Ok(());
        };
        Err(SceneError::OffWorkspace {
            what,
            at_mm,
            robot: self.robots[i].name.clone(),
            radius_mm,
            reach_mm,
            mass_g,
        })
    }
}
