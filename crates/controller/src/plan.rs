//! Whole-body path planning on the robot's workspace surface (the paper's Figure 11: carry an
//! object through a confined space without touching anything).
//!
//! The robot has two degrees of freedom: its tip moves on a curved surface, and one tip XY
//! position fixes the whole shape. So the configuration space is the reachable tip XY disc.
//! A configuration is *free* when the whole body (the backbone from the forward kinematics
//! with the carried mass, inflated by the disks' radius) keeps at least the margin from every
//! [`Obstacle`]. Each configuration is evaluated as the trajectory projection does: inverse
//! kinematics from the XY target with the load and the pretension, then the forward
//! kinematics at those tensions for the body.
//!
//! [`plan`] lays a square grid over the disc (cells evaluated lazily and cached), searches it
//! with A* (Hart, Nilsson and Raphael 1968; 8-connected, Euclidean edge costs and heuristic),
//! shortens the grid path by line-of-sight smoothing (each shortcut checked at fine steps),
//! and times the result rest-to-rest with a quintic (minimum-jerk) profile on every segment,
//! so the speed never exceeds the limit and the reference stays on the checked polyline.
//! When no path exists, the error names the obstacle that blocks it and where.
//!
//! Frames and units: base frame (+Z along the undeformed backbone, the hanging robot's tip
//! below the base), metres in the API (`_m`), millimetres in error messages (`_mm`).
//!
//! ```
//! use smarod_controller::plan::{BodyModel, Obstacle, PlanOptions, plan};
//! use smarod_cosserat::Robot;
//!
//! let robot = Robot::paper();
//! // A post 12 mm across hangs 10 mm beside the straight rod, from 80 mm below the base.
//! let post = Obstacle::vertical_cylinder("post", [0.0, -0.010], 0.080, 0.200, 0.006);
//! // Disks of 10 mm radius, 2 mm of margin.
//! let mut options = PlanOptions::new(BodyModel::new(0.010, 0.002));
//! options.max_speed_m_per_s = 2e-3;
//! let p = plan(&robot, &[post], [-0.040, 0.0], [0.040, 0.0], &options).unwrap();
//! // The straight line would take the rod through the post: the plan bends around it.
//! assert!(p.corners_m.len() > 2);
//! assert!(p.min_clearance.clearance_m >= 0.002);
//! assert!(p.trajectory.max_speed_m_per_s() <= 2e-3 * (1.0 + 1e-9));
//! ```

use crate::trajectory::{Trajectory, Waypoint};
use smarod_cosserat::{
    BACKBONE_POINTS, FkInput, Gravity, Guess, IkInput, MAX_LOAD_KG, Robot, Target, TendonMotion,
};
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashSet};
use std::fmt;

// ---------------------------------------------------------------------------------------------
// Obstacles
// ---------------------------------------------------------------------------------------------

/// The solid shape of an obstacle, in the robot's base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// An axis-aligned box between two corners.
    Box {
        /// Corner with the smallest coordinates.
        min_m: [f64; 3],
        /// Corner with the largest coordinates.
        max_m: [f64; 3],
    },
    /// A solid cylinder with flat caps, its axis from `a_m` to `b_m` (any direction).
    Cylinder {
        /// Centre of one cap.
        a_m: [f64; 3],
        /// Centre of the other cap.
        b_m: [f64; 3],
        /// Radius.
        radius_m: f64,
    },
    /// Everything on one side of a plane: the solid lies behind the plane, opposite the
    /// normal (the normal points into free space).
    HalfSpace {
        /// A point on the plane.
        point_m: [f64; 3],
        /// Normal toward free space (any length but zero; normalised when used).
        normal: [f64; 3],
    },
}

impl Shape {
    /// Signed distance from `p_m` to the shape's surface, metres: positive outside, negative
    /// inside (exact for all three kinds, corners and cap rims included).
    pub fn signed_distance_m(&self, p_m: [f64; 3]) -> f64 {
        match *self {
            Shape::Box { min_m, max_m } => {
                let mut outside2 = 0.0;
                let mut inside = f64::NEG_INFINITY;
                for k in 0..3 {
                    let c = 0.5 * (min_m[k] + max_m[k]);
                    let h = 0.5 * (max_m[k] - min_m[k]);
                    let q = (p_m[k] - c).abs() - h;
                    if q > 0.0 {
                        outside2 += q * q;
                    }
                    inside = inside.max(q);
                }
                if outside2 > 0.0 {
                    outside2.sqrt()
                } else {
                    inside
                }
            }
            Shape::Cylinder { a_m, b_m, radius_m } => {
                let axis = sub(b_m, a_m);
                let len = norm(axis);
                let u = scale(axis, 1.0 / len);
                let ap = sub(p_m, a_m);
                let t = dot(ap, u);
                let radial = norm(sub(ap, scale(u, t))) - radius_m;
                let along = (-t).max(t - len);
                if radial <= 0.0 && along <= 0.0 {
                    radial.max(along)
                } else {
                    radial.max(0.0).hypot(along.max(0.0))
                }
            }
            Shape::HalfSpace { point_m, normal } => {
                let n = norm(normal);
                dot(sub(p_m, point_m), normal) / n
            }
        }
    }

    /// Checks the shape: finite numbers, a box with min < max on every axis, a cylinder with
    /// a positive radius and distinct ends, a plane with a non-zero normal. Returns the
    /// offending quantity, its value and its limit.
    fn check(&self) -> Result<(), (&'static str, f64, &'static str)> {
        let finite =
            |what: &'static str, v: &[f64]| -> Result<(), (&'static str, f64, &'static str)> {
                match v.iter().find(|x| !x.is_finite()) {
                    Some(&x) => Err((what, x, "must be finite")),
                    None => Ok(()),
                }
            };
        match *self {
            Shape::Box { min_m, max_m } => {
                finite("box min_m", &min_m)?;
                finite("box max_m", &max_m)?;
                for k in 0..3 {
                    if max_m[k] <= min_m[k] {
                        return Err((
                            "box size (max_m - min_m)",
                            max_m[k] - min_m[k],
                            "must be > 0 on every axis",
                        ));
                    }
                }
            }
            Shape::Cylinder { a_m, b_m, radius_m } => {
                finite("cylinder a_m", &a_m)?;
                finite("cylinder b_m", &b_m)?;
                finite("cylinder radius_m", &[radius_m])?;
                if radius_m <= 0.0 {
                    return Err(("cylinder radius_m", radius_m, "must be > 0"));
                }
                let len = norm(sub(b_m, a_m));
                if len <= 0.0 {
                    return Err(("cylinder length |b_m - a_m|", len, "must be > 0"));
                }
            }
            Shape::HalfSpace { point_m, normal } => {
                finite("plane point_m", &point_m)?;
                finite("plane normal", &normal)?;
                let n = norm(normal);
                if n <= 1e-12 {
                    return Err(("plane normal length", n, "must be > 1e-12"));
                }
            }
        }
        Ok(())
    }
}

/// A named obstacle in the robot's base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Name used in reports and errors.
    pub name: String,
    /// The solid.
    pub shape: Shape,
}

impl Obstacle {
    /// An axis-aligned box between the corners `min_m` and `max_m`.
    pub fn cuboid(name: &str, min_m: [f64; 3], max_m: [f64; 3]) -> Self {
        Self {
            name: name.to_string(),
            shape: Shape::Box { min_m, max_m },
        }
    }

    /// A cylinder with flat caps, its axis from `a_m` to `b_m`.
    pub fn cylinder(name: &str, a_m: [f64; 3], b_m: [f64; 3], radius_m: f64) -> Self {
        Self {
            name: name.to_string(),
            shape: Shape::Cylinder { a_m, b_m, radius_m },
        }
    }

    /// A cylinder along Z (the hanging robot's vertical) at `centre_xy_m`, from `z_min_m` to
    /// `z_max_m`.
    pub fn vertical_cylinder(
        name: &str,
        centre_xy_m: [f64; 2],
        z_min_m: f64,
        z_max_m: f64,
        radius_m: f64,
    ) -> Self {
        let [x, y] = centre_xy_m;
        Self::cylinder(name, [x, y, z_min_m], [x, y, z_max_m], radius_m)
    }

    /// The half-space behind the plane through `point_m` with `normal` pointing into free
    /// space (a floor, a table, a wall of the cage).
    pub fn half_space(name: &str, point_m: [f64; 3], normal: [f64; 3]) -> Self {
        Self {
            name: name.to_string(),
            shape: Shape::HalfSpace { point_m, normal },
        }
    }

    /// Signed distance from `p_m` to the obstacle, metres (negative inside).
    pub fn signed_distance_m(&self, p_m: [f64; 3]) -> f64 {
        self.shape.signed_distance_m(p_m)
    }
}

// ---------------------------------------------------------------------------------------------
// Body clearance
// ---------------------------------------------------------------------------------------------

/// How the body is inflated and sampled for the clearance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyModel {
    /// Radius of the disks: every backbone point is the centre of a ball of this radius (the
    /// rod model has no disk radius, so the caller gives the robot's).
    pub disk_radius_m: f64,
    /// Clearance the plan must keep from every obstacle, beyond the disks.
    pub margin_m: f64,
    /// Largest spacing of the clearance samples along the backbone (the model's backbone
    /// points are subdivided to at most this).
    pub sample_spacing_m: f64,
    /// Radius of a ball carried under the cup, m (0: none): a ball of this radius whose
    /// centre lies this far beyond the tip along the tip's tangent is part of the body.
    pub payload_radius_m: f64,
}

impl BodyModel {
    /// A body of disks of `disk_radius_m` with `margin_m` of clearance, sampled every 2 mm.
    pub fn new(disk_radius_m: f64, margin_m: f64) -> Self {
        Self {
            disk_radius_m,
            margin_m,
            sample_spacing_m: 2e-3,
            payload_radius_m: 0.0,
        }
    }

    fn check(&self) -> Result<(), PlanError> {
        check_range(
            "disk_radius_m",
            self.disk_radius_m,
            0.0,
            0.1,
            "must be in [0, 0.1] m",
        )?;
        check_range("margin_m", self.margin_m, 0.0, 0.1, "must be in [0, 0.1] m")?;
        check_range(
            "payload_radius_m",
            self.payload_radius_m,
            0.0,
            0.1,
            "must be in [0, 0.1] m",
        )?;
        check_range(
            "sample_spacing_m",
            self.sample_spacing_m,
            1e-4,
            0.05,
            "must be in [1e-4, 0.05] m",
        )?;
        Ok(())
    }
}

/// The smallest clearance of a body and where it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clearance {
    /// Distance from the inflated body (backbone balls of the disk radius) to the nearest
    /// obstacle, metres; negative when they overlap, +∞ without obstacles.
    pub clearance_m: f64,
    /// Index of that obstacle (`None` without obstacles).
    pub obstacle: Option<usize>,
    /// Arc length of the backbone point, from the base, metres.
    pub arc_length_m: f64,
    /// That backbone point, base frame.
    pub point_m: [f64; 3],
}

impl Clearance {
    const NONE: Clearance = Clearance {
        clearance_m: f64::INFINITY,
        obstacle: None,
        arc_length_m: 0.0,
        point_m: [0.0; 3],
    };
}

/// Visits the body's clearance samples: the backbone points, each segment subdivided to at
/// most `body.sample_spacing_m`, with their arc length.
fn for_each_sample(
    backbone_m: &[[f64; 3]],
    length_m: f64,
    spacing_m: f64,
    mut f: impl FnMut([f64; 3], f64),
) {
    let segments = backbone_m.len().saturating_sub(1);
    if segments == 0 {
        if let Some(&p) = backbone_m.first() {
            f(p, 0.0);
        }
        return;
    }
    let ds = length_m / segments as f64;
    for k in 0..segments {
        let a = backbone_m[k];
        let b = backbone_m[k + 1];
        let n = ((norm(sub(b, a)) / spacing_m).ceil() as usize).clamp(1, 1000);
        for q in 0..n {
            let t = q as f64 / n as f64;
            f(lerp3(a, b, t), (k as f64 + t) * ds);
        }
    }
    if let Some(&p) = backbone_m.last() {
        f(p, length_m);
    }
}

/// Clearance of a backbone polyline (base to tip, points equally spaced in arc length over
/// `length_m`) inflated by the disks' radius, and of the carried ball
/// ([`BodyModel::payload_radius_m`], its arc length reported as `length_m` plus its radius);
/// `per_obstacle_m`, when given (one entry per
/// obstacle), receives each obstacle's own smallest clearance.
pub fn backbone_clearance(
    backbone_m: &[[f64; 3]],
    length_m: f64,
    obstacles: &[Obstacle],
    body: &BodyModel,
    mut per_obstacle_m: Option<&mut [f64]>,
) -> Clearance {
    if let Some(out) = per_obstacle_m.as_deref_mut() {
        out.fill(f64::INFINITY);
    }
    let mut best = Clearance::NONE;
    let mut visit = |p: [f64; 3], s: f64, radius_m: f64| {
        for (k, o) in obstacles.iter().enumerate() {
            let c = o.signed_distance_m(p) - radius_m;
            if let Some(out) = per_obstacle_m.as_deref_mut() {
                if let Some(slot) = out.get_mut(k) {
                    *slot = slot.min(c);
                }
            }
            if c < best.clearance_m {
                best = Clearance {
                    clearance_m: c,
                    obstacle: Some(k),
                    arc_length_m: s,
                    point_m: p,
                };
            }
        }
    };
    for_each_sample(backbone_m, length_m, body.sample_spacing_m, |p, s| {
        visit(p, s, body.disk_radius_m);
    });
    if let Some(centre) = payload_centre_m(backbone_m, body.payload_radius_m) {
        visit(
            centre,
            length_m + body.payload_radius_m,
            body.payload_radius_m,
        );
    }
    best
}

/// Centre of a carried ball of `radius_m` under the cup: `radius_m` beyond the tip along the
/// last backbone segment's direction (`None` without a ball or a segment).
pub fn payload_centre_m(backbone_m: &[[f64; 3]], radius_m: f64) -> Option<[f64; 3]> {
    if radius_m <= 0.0 || backbone_m.len() < 2 {
        return None;
    }
    let tip = backbone_m[backbone_m.len() - 1];
    let before = backbone_m[backbone_m.len() - 2];
    let d = sub(tip, before);
    let n = norm(d);
    if n <= 0.0 {
        return None;
    }
    Some([
        tip[0] + d[0] / n * radius_m,
        tip[1] + d[1] / n * radius_m,
        tip[2] + d[2] / n * radius_m,
    ])
}

/// Body clearance of the configuration at load-cell `tensions_n` (every tendon pulling in)
/// with `load_kg` carried: the backbone from the forward kinematics, inflated by the disks'
/// radius, against every obstacle. `guess` warm-starts the forward kinematics.
pub fn body_clearance(
    robot: &Robot,
    obstacles: &[Obstacle],
    body: &BodyModel,
    tensions_n: [f64; 3],
    load_kg: f64,
    gravity: Gravity,
    guess: &mut Guess,
) -> Result<Clearance, PlanError> {
    body.check()?;
    check_obstacles(obstacles)?;
    let fk = robot
        .forward(
            &FkInput {
                tensions_n,
                load_kg,
                gravity,
                motion: [TendonMotion::PullIn; 3],
            },
            guess,
        )
        .map_err(|source| PlanError::Solver {
            xy_mm: [f64::NAN, f64::NAN],
            source,
        })?;
    Ok(backbone_clearance(
        &fk.backbone_m,
        robot.rod.length_m,
        obstacles,
        body,
        None,
    ))
}

// ---------------------------------------------------------------------------------------------
// Options, results and errors
// ---------------------------------------------------------------------------------------------

/// Everything the planner assumes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOptions {
    /// Carried mass, kg (the weighed object).
    pub load_kg: f64,
    /// Gravity in the base frame.
    pub gravity: Gravity,
    /// Pretension added to all three tendons, N (as the tension loop will run).
    pub pretension_n: f64,
    /// The body's inflation and margin.
    pub body: BodyModel,
    /// Grid spacing of the configuration space (tip XY), metres.
    pub cell_m: f64,
    /// Extra clearance demanded of every checked configuration (grid nodes and the fine
    /// steps along a shortcut) beyond the margin, metres, so that the configurations between
    /// two checks keep the margin too.
    pub guard_m: f64,
    /// Largest step between two configurations checked along a segment, metres.
    pub check_step_m: f64,
    /// Speed limit of the tip in XY, m/s.
    pub max_speed_m_per_s: f64,
    /// Time between two samples of the timed reference, s.
    pub sample_period_s: f64,
    /// Greatest number of grid edges found blocked between their nodes and searched around
    /// again before the planner gives up.
    pub max_repairs: usize,
}

impl PlanOptions {
    /// No load, the hanging robot, no pretension, 3 mm cells, 0.5 mm checks with a 0.5 mm
    /// guard, 0.8 mm/s (the tracking default), a sample every 0.1 s.
    pub fn new(body: BodyModel) -> Self {
        Self {
            load_kg: 0.0,
            gravity: Gravity::HANGING,
            pretension_n: 0.0,
            body,
            cell_m: 3e-3,
            guard_m: 0.5e-3,
            check_step_m: 0.5e-3,
            max_speed_m_per_s: 0.8e-3,
            sample_period_s: 0.1,
            max_repairs: 64,
        }
    }

    fn check(&self) -> Result<(), PlanError> {
        self.body.check()?;
        check_range(
            "load_kg",
            self.load_kg,
            0.0,
            MAX_LOAD_KG,
            "must be in [0, 0.5] kg (the load cells' range)",
        )?;
        check_range(
            "pretension_n",
            self.pretension_n,
            0.0,
            smarod_cosserat::MAX_TENSION_N,
            "must be in [0, 7] N",
        )?;
        check_range("cell_m", self.cell_m, 2e-4, 0.02, "must be in [0.2, 20] mm")?;
        check_range("guard_m", self.guard_m, 0.0, 0.01, "must be in [0, 10] mm")?;
        check_range(
            "check_step_m",
            self.check_step_m,
            1e-5,
            self.cell_m,
            "must be in [0.01 mm, cell_m]",
        )?;
        check_range(
            "max_speed_m_per_s",
            self.max_speed_m_per_s,
            1e-6,
            0.1,
            "must be in (0, 0.1] m/s",
        )?;
        check_range(
            "sample_period_s",
            self.sample_period_s,
            1e-3,
            10.0,
            "must be in [0.001, 10] s",
        )?;
        Ok(())
    }

    fn threshold_m(&self) -> f64 {
        self.body.margin_m + self.guard_m
    }
}

fn check_range(
    name: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    limit: &'static str,
) -> Result<(), PlanError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(PlanError::BadOption { name, value, limit })
    }
}

fn check_obstacles(obstacles: &[Obstacle]) -> Result<(), PlanError> {
    for (index, o) in obstacles.iter().enumerate() {
        o.shape
            .check()
            .map_err(|(what, value, limit)| PlanError::BadObstacle {
                index,
                name: o.name.clone(),
                what,
                value,
                limit,
            })?;
    }
    Ok(())
}

/// Which end of the path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endpoint {
    /// Where the path starts.
    Start,
    /// Where it must end.
    Goal,
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Endpoint::Start => "start",
            Endpoint::Goal => "goal",
        })
    }
}

/// How the blocking obstacle of a [`PlanError::NoPath`] was found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Blocking {
    /// Without this obstacle a path exists (of the obstacles that alone block, the one whose
    /// removal gives the shortest path).
    Sole,
    /// No single obstacle's removal opens a path; this one blocks the largest part of the
    /// straight segment from start to goal (`fraction` of its length).
    StraightLine {
        /// Blocked fraction of the straight segment, 0–1.
        fraction: f64,
    },
}

impl fmt::Display for Blocking {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Blocking::Sole => f.write_str("without it a path exists"),
            Blocking::StraightLine { fraction } => write!(
                f,
                "no single obstacle's removal opens a path; it blocks {:.0} % of the straight line",
                fraction * 100.0
            ),
        }
    }
}

/// Why a plan was refused. Every variant names the value and the limit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// An option is out of range.
    #[error("{name} = {value} is out of range: {limit}")]
    BadOption {
        /// The option.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range, in words.
        limit: &'static str,
    },
    /// An obstacle cannot be used.
    #[error("obstacle {index} '{name}': {what} = {value} {limit}")]
    BadObstacle {
        /// Its index.
        index: usize,
        /// Its name.
        name: String,
        /// The offending quantity.
        what: &'static str,
        /// Its value.
        value: f64,
        /// The rule it breaks.
        limit: &'static str,
    },
    /// The start or the goal is off the workspace.
    #[error(
        "the {which} ({:.2}, {:.2}) mm is outside the workspace: {radius_mm:.2} mm from the axis, the reach in that direction is {reach_mm:.2} mm{}",
        xy_mm[0], xy_mm[1],
        if *tension_limited { " (it needs a tension above the springs' limit)" } else { "" }
    )]
    Unreachable {
        /// Which end.
        which: Endpoint,
        /// The point, millimetres.
        xy_mm: [f64; 2],
        /// Its distance from the robot's axis, millimetres.
        radius_mm: f64,
        /// How far the tip reaches in that direction with the load, millimetres.
        reach_mm: f64,
        /// Distance from the point to the nearest reachable tip position, millimetres.
        off_surface_mm: f64,
        /// True when the rod could reach it but a spring could not pull hard enough.
        tension_limited: bool,
    },
    /// The body at the start or the goal is too close to an obstacle.
    #[error(
        "the {which} ({:.2}, {:.2}) mm puts the body {clearance_mm:.2} mm from obstacle {obstacle} '{name}' at s = {arc_length_mm:.1} mm: the plan needs at least {required_mm:.2} mm",
        xy_mm[0], xy_mm[1]
    )]
    EndpointBlocked {
        /// Which end.
        which: Endpoint,
        /// The point, millimetres.
        xy_mm: [f64; 2],
        /// Index of the nearest obstacle.
        obstacle: usize,
        /// Its name.
        name: String,
        /// The body's clearance from it, millimetres.
        clearance_mm: f64,
        /// The clearance needed (margin plus guard), millimetres.
        required_mm: f64,
        /// Arc length of the closest backbone point, millimetres.
        arc_length_mm: f64,
    },
    /// No clear path joins start and goal; `name` blocks it.
    #[error(
        "no clear path from start to goal: obstacle {obstacle} '{name}' blocks it at ({:.1}, {:.1}) mm ({reason})",
        at_xy_mm[0], at_xy_mm[1]
    )]
    NoPath {
        /// Index of the blocking obstacle.
        obstacle: usize,
        /// Its name.
        name: String,
        /// Tip position where it blocks, millimetres: the configuration closest to it on the
        /// path that exists without it (or the first it blocks on the straight line).
        at_xy_mm: [f64; 2],
        /// How it was singled out.
        reason: Blocking,
    },
    /// No path on this grid, and no obstacle blocks the straight line: the free space is
    /// narrower than the grid sees.
    #[error(
        "no clear path on the {cell_mm:.2} mm grid after {repairs} repairs, though no obstacle blocks the straight line: use a finer grid (cell_m)"
    )]
    GridTooCoarse {
        /// The grid spacing, millimetres.
        cell_mm: f64,
        /// Blocked edges searched around.
        repairs: usize,
    },
    /// A sample of the timed reference came closer than the margin (a guard too small for
    /// the check step).
    #[error(
        "the reference at ({:.2}, {:.2}) mm leaves {clearance_mm:.3} mm of clearance, below the margin {margin_mm:.3} mm: raise guard_m or lower check_step_m",
        xy_mm[0], xy_mm[1]
    )]
    SampleTooClose {
        /// The sample, millimetres.
        xy_mm: [f64; 2],
        /// Its clearance, millimetres.
        clearance_mm: f64,
        /// The margin, millimetres.
        margin_mm: f64,
    },
    /// A sample of the timed reference is off the workspace (a segment checked at fine steps
    /// stays on it, so this means the check step is too coarse near the rim).
    #[error(
        "the reference at ({:.2}, {:.2}) mm is off the workspace: {radius_mm:.2} mm from the axis, the reach there is {reach_mm:.2} mm",
        xy_mm[0], xy_mm[1]
    )]
    SampleUnreachable {
        /// The sample, millimetres.
        xy_mm: [f64; 2],
        /// Its distance from the axis, millimetres.
        radius_mm: f64,
        /// The reach in its direction, millimetres.
        reach_mm: f64,
    },
    /// The rod model failed at a point that had to be solved.
    #[error("the rod model failed at ({:.2}, {:.2}) mm: {source}", xy_mm[0], xy_mm[1])]
    Solver {
        /// The tip target, millimetres (NaN for a configuration given by tensions).
        xy_mm: [f64; 2],
        /// The model's error.
        source: smarod_cosserat::Error,
    },
}

/// A planned, timed path.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The timed reference (tip XY), one sample every `sample_period_s` plus every corner,
    /// usable as the tracking loop's trajectory.
    pub trajectory: Trajectory,
    /// Load-cell tensions of every sample of `trajectory` (feed-forward for the loop), N.
    pub tensions_n: Vec<[f64; 3]>,
    /// Body clearance of every sample of `trajectory`, metres.
    pub clearance_m: Vec<f64>,
    /// The smoothed polyline (start, corners, goal), metres.
    pub corners_m: Vec<[f64; 2]>,
    /// The grid path A* found, before smoothing (start and goal included), metres.
    pub grid_path_m: Vec<[f64; 2]>,
    /// Length of the smoothed polyline, metres.
    pub length_m: f64,
    /// Smallest body clearance over the samples of `trajectory`.
    pub min_clearance: Clearance,
    /// Work done.
    pub stats: PlanStats,
}

/// What the planning cost.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanStats {
    /// Grid nodes evaluated (inverse + forward kinematics).
    pub nodes_evaluated: usize,
    /// Grid nodes in the workspace disc.
    pub nodes_in_disc: usize,
    /// Configurations evaluated along segments (fine checks, the samples' verification).
    pub segment_checks: usize,
    /// Blocked grid edges searched around.
    pub repairs: usize,
    /// The reach used to bound the grid, metres.
    pub reach_m: f64,
}

/// A path on the grid alone (no smoothing), for comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct GridPath {
    /// Start, grid nodes, goal, metres.
    pub points_m: Vec<[f64; 2]>,
    /// Its length, metres.
    pub length_m: f64,
    /// Work done.
    pub stats: PlanStats,
}

/// How a grid is searched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Search {
    /// A* with the Euclidean distance to the goal as heuristic.
    AStar,
    /// Dijkstra (no heuristic): the same shortest path, more nodes visited.
    Dijkstra,
}

// ---------------------------------------------------------------------------------------------
// The configuration space
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Node {
    Unknown,
    /// Off the workspace, or the model failed.
    Outside,
    Evaluated,
}

/// One evaluated configuration.
struct Config {
    tensions_n: [f64; 3],
    clearance: Clearance,
}

/// The lazily evaluated grid over the tip XY disc.
struct Space<'a> {
    robot: &'a Robot,
    obstacles: &'a [Obstacle],
    opts: PlanOptions,
    reach_m: f64,
    half: i64,
    side: usize,
    nodes: Vec<Node>,
    /// Per node and obstacle, its clearance (n_nodes × n_obstacles).
    clear: Vec<f64>,
    guesses: Vec<Option<Guess>>,
    evaluated: usize,
    segment_checks: usize,
    scratch: Vec<f64>,
}

const START: usize = usize::MAX - 1;
const GOAL: usize = usize::MAX;

impl<'a> Space<'a> {
    fn new(
        robot: &'a Robot,
        obstacles: &'a [Obstacle],
        opts: PlanOptions,
        reach_m: f64,
    ) -> Result<Self, PlanError> {
        let half = (reach_m / opts.cell_m).ceil() as i64 + 1;
        let side = (2 * half + 1) as usize;
        let n = side * side;
        if n > 4_000_000 {
            return Err(PlanError::BadOption {
                name: "cell_m",
                value: opts.cell_m,
                limit: "gives more than 4 million grid nodes over the workspace",
            });
        }
        Ok(Self {
            robot,
            obstacles,
            opts,
            reach_m,
            half,
            side,
            nodes: vec![Node::Unknown; n],
            clear: vec![f64::INFINITY; n * obstacles.len()],
            guesses: vec![None; n],
            evaluated: 0,
            segment_checks: 0,
            scratch: vec![0.0; obstacles.len()],
        })
    }

    fn xy(&self, id: usize) -> [f64; 2] {
        let i = (id % self.side) as i64 - self.half;
        let j = (id / self.side) as i64 - self.half;
        [i as f64 * self.opts.cell_m, j as f64 * self.opts.cell_m]
    }

    fn id(&self, i: i64, j: i64) -> Option<usize> {
        let (a, b) = (i + self.half, j + self.half);
        let s = self.side as i64;
        if (0..s).contains(&a) && (0..s).contains(&b) {
            Some((b * s + a) as usize)
        } else {
            None
        }
    }

    fn ij(&self, id: usize) -> (i64, i64) {
        (
            (id % self.side) as i64 - self.half,
            (id / self.side) as i64 - self.half,
        )
    }

    /// Solves one tip XY target: IK with the load and pretension, FK at its tensions, the
    /// body's clearance (each obstacle's into `per_obstacle`). `None` off the workspace.
    fn solve(
        &mut self,
        xy_m: [f64; 2],
        guess: &mut Guess,
        per_obstacle: Option<&mut [f64]>,
    ) -> Result<Option<Config>, smarod_cosserat::Error> {
        let ik = self.robot.inverse(
            &IkInput {
                target: Target::Xy(xy_m),
                load_kg: self.opts.load_kg,
                gravity: self.opts.gravity,
                pretension_n: self.opts.pretension_n,
            },
            guess,
        )?;
        if !ik.reachable {
            return Ok(None);
        }
        let fk = self.robot.forward(
            &FkInput {
                tensions_n: ik.tensions_n,
                load_kg: self.opts.load_kg,
                gravity: self.opts.gravity,
                motion: [TendonMotion::PullIn; 3],
            },
            guess,
        )?;
        let backbone: &[[f64; 3]; BACKBONE_POINTS] = &fk.backbone_m;
        let clearance = backbone_clearance(
            backbone,
            self.robot.rod.length_m,
            self.obstacles,
            &self.opts.body,
            per_obstacle,
        );
        Ok(Some(Config {
            tensions_n: ik.tensions_n,
            clearance,
        }))
    }

    /// Evaluates node `id` (once), warm-started from node `from`'s answer when there is one.
    fn eval(&mut self, id: usize, from: Option<usize>) {
        if self.nodes[id] != Node::Unknown {
            return;
        }
        let xy = self.xy(id);
        if xy[0].hypot(xy[1]) > self.reach_m + self.opts.cell_m {
            self.nodes[id] = Node::Outside;
            return;
        }
        let mut guess = from
            .and_then(|f| self.guesses.get(f).copied().flatten())
            .unwrap_or_default();
        let mut per = std::mem::take(&mut self.scratch);
        let result = self.solve(xy, &mut guess, Some(&mut per));
        self.evaluated += 1;
        match result {
            Ok(Some(_)) => {
                let n = self.obstacles.len();
                self.clear[id * n..(id + 1) * n].copy_from_slice(&per);
                self.nodes[id] = Node::Evaluated;
                self.guesses[id] = Some(guess);
            }
            Ok(None) | Err(_) => self.nodes[id] = Node::Outside,
        }
        self.scratch = per;
    }

    /// Node clearance, ignoring obstacle `ignore`; `None` off the workspace.
    fn node_clearance(&self, id: usize, ignore: Option<usize>) -> Option<f64> {
        if self.nodes[id] != Node::Evaluated {
            return None;
        }
        let n = self.obstacles.len();
        Some(
            self.clear[id * n..(id + 1) * n]
                .iter()
                .enumerate()
                .filter(|(k, _)| Some(*k) != ignore)
                .map(|(_, c)| *c)
                .fold(f64::INFINITY, f64::min),
        )
    }

    fn free(&mut self, id: usize, from: Option<usize>, ignore: Option<usize>) -> bool {
        self.eval(id, from);
        self.node_clearance(id, ignore)
            .is_some_and(|c| c >= self.opts.threshold_m())
    }

    /// The grid node nearest `xy_m` whose free-ness would be decided, if it exists.
    fn nearest(&self, xy_m: [f64; 2]) -> Option<usize> {
        let h = self.opts.cell_m;
        self.id((xy_m[0] / h).round() as i64, (xy_m[1] / h).round() as i64)
    }

    /// Walks the segment `a → b` at fine steps; `Ok(min clearance)` if every configuration
    /// keeps the threshold, `Err(xy)` at the first that does not (or leaves the workspace).
    /// `ignore` leaves one obstacle out.
    fn segment(
        &mut self,
        a: [f64; 2],
        b: [f64; 2],
        ignore: Option<usize>,
    ) -> Result<f64, [f64; 2]> {
        let len = dist2(a, b);
        let steps = ((len / self.opts.check_step_m).ceil() as usize).max(1);
        let mut guess = self
            .nearest(a)
            .and_then(|id| self.guesses[id])
            .unwrap_or_default();
        let mut per = std::mem::take(&mut self.scratch);
        let mut min = f64::INFINITY;
        let mut result = Ok(0.0);
        for q in 0..=steps {
            let p = lerp2(a, b, q as f64 / steps as f64);
            self.segment_checks += 1;
            let c = match self.solve(p, &mut guess, Some(&mut per)) {
                Ok(Some(_)) => per
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| Some(*k) != ignore)
                    .map(|(_, c)| *c)
                    .fold(f64::INFINITY, f64::min),
                _ => f64::NEG_INFINITY,
            };
            min = min.min(c);
            if c < self.opts.threshold_m() {
                result = Err(p);
                break;
            }
        }
        self.scratch = per;
        result.map(|_| min)
    }

    /// Cheap test of a shortcut on the cached grid: every node nearest a point of the
    /// segment (every half cell, away from the ends) is free.
    fn coarse(&mut self, a: [f64; 2], b: [f64; 2]) -> bool {
        let h = self.opts.cell_m;
        let len = dist2(a, b);
        let steps = ((2.0 * len / h).ceil() as usize).max(1);
        let mut prev = None;
        for q in 1..steps {
            let t = q as f64 / steps as f64;
            if t * len < 0.75 * h || (1.0 - t) * len < 0.75 * h {
                continue;
            }
            let Some(id) = self.nearest(lerp2(a, b, t)) else {
                return false;
            };
            if !self.free(id, prev, None) {
                return false;
            }
            prev = Some(id);
        }
        true
    }
}

/// Total-ordered f64 for the open list (smallest first).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Open {
    f: f64,
    g: f64,
    id: usize,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .f
            .total_cmp(&self.f)
            .then_with(|| other.g.total_cmp(&self.g))
            .then_with(|| self.id.cmp(&other.id))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The search's result: node ids from START to GOAL.
struct Found {
    ids: Vec<usize>,
}

struct GridSearch<'s, 'a> {
    space: &'s mut Space<'a>,
    start: [f64; 2],
    goal: [f64; 2],
    ignore: Option<usize>,
    banned: HashSet<(usize, usize)>,
    /// Grid nodes joined to the start / the goal by a checked segment.
    start_links: Vec<usize>,
    goal_links: Vec<usize>,
}

impl<'s, 'a> GridSearch<'s, 'a> {
    fn new(
        space: &'s mut Space<'a>,
        start: [f64; 2],
        goal: [f64; 2],
        ignore: Option<usize>,
    ) -> Self {
        let mut s = Self {
            space,
            start,
            goal,
            ignore,
            banned: HashSet::new(),
            start_links: Vec::new(),
            goal_links: Vec::new(),
        };
        s.start_links = s.links(start);
        s.goal_links = s.links(goal);
        s
    }

    /// Free grid nodes around `p` (its cell's corners and their neighbours) joined to it by
    /// a checked segment.
    fn links(&mut self, p: [f64; 2]) -> Vec<usize> {
        let h = self.space.opts.cell_m;
        let (ci, cj) = ((p[0] / h).floor() as i64, (p[1] / h).floor() as i64);
        let mut out = Vec::new();
        let from = self.space.nearest(p);
        for dj in -1..=2 {
            for di in -1..=2 {
                let Some(id) = self.space.id(ci + di, cj + dj) else {
                    continue;
                };
                if !self.space.free(id, from, self.ignore) {
                    continue;
                }
                let q = self.space.xy(id);
                if dist2(p, q) <= 1.5 * h && self.space.segment(p, q, self.ignore).is_ok() {
                    out.push(id);
                }
            }
        }
        out
    }

    fn point(&self, id: usize) -> [f64; 2] {
        match id {
            START => self.start,
            GOAL => self.goal,
            _ => self.space.xy(id),
        }
    }

    /// A* (or Dijkstra with `weight` 0) from START to GOAL over free nodes.
    fn run(&mut self, weight: f64) -> Option<Found> {
        let n = self.space.nodes.len();
        let mut g = vec![f64::INFINITY; n];
        let mut parent = vec![usize::MAX; n];
        let mut closed = vec![false; n];
        let mut heap = BinaryHeap::new();
        let goal = self.goal;
        let h = |p: [f64; 2]| weight * dist2(p, goal);
        for &id in &self.start_links {
            if self.banned.contains(&(START, id)) {
                continue;
            }
            let c = dist2(self.start, self.space.xy(id));
            if c < g[id] {
                g[id] = c;
                parent[id] = START;
                heap.push(Open {
                    f: c + h(self.space.xy(id)),
                    g: c,
                    id,
                });
            }
        }
        let goal_links: HashSet<usize> = self.goal_links.iter().copied().collect();
        let mut best_goal = (f64::INFINITY, usize::MAX);
        while let Some(Open { f, g: gc, id }) = heap.pop() {
            if f >= best_goal.0 {
                break;
            }
            if closed[id] || gc > g[id] {
                continue;
            }
            closed[id] = true;
            let here = self.space.xy(id);
            if goal_links.contains(&id) && !self.banned.contains(&(id, GOAL)) {
                let c = gc + dist2(here, goal);
                if c < best_goal.0 {
                    best_goal = (c, id);
                }
            }
            let (i, j) = self.space.ij(id);
            for (di, dj) in [
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (1, -1),
                (-1, 1),
                (-1, -1),
            ] {
                let Some(nb) = self.space.id(i + di, j + dj) else {
                    continue;
                };
                if closed[nb] || self.banned.contains(&(id, nb)) {
                    continue;
                }
                if !self.space.free(nb, Some(id), self.ignore) {
                    continue;
                }
                let step = if di != 0 && dj != 0 {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                } * self.space.opts.cell_m;
                let c = gc + step;
                if c < g[nb] {
                    g[nb] = c;
                    parent[nb] = id;
                    let p = self.space.xy(nb);
                    heap.push(Open {
                        f: c + h(p),
                        g: c,
                        id: nb,
                    });
                }
            }
        }
        if best_goal.1 == usize::MAX {
            return None;
        }
        let mut ids = vec![GOAL];
        let mut cur = best_goal.1;
        while cur != START {
            ids.push(cur);
            cur = parent[cur];
            if ids.len() > n + 2 {
                return None;
            }
        }
        ids.push(START);
        ids.reverse();
        Some(Found { ids })
    }
}

// ---------------------------------------------------------------------------------------------
// The planner
// ---------------------------------------------------------------------------------------------

/// How far the tip reaches along azimuth `azimuth_rad` with the options' load (bisection on
/// the inverse kinematics' reachability, 0.01 mm).
pub fn reach_m(robot: &Robot, azimuth_rad: f64, options: &PlanOptions) -> f64 {
    let (s, c) = azimuth_rad.sin_cos();
    let mut lo = 0.0;
    let mut hi = robot.rod.length_m;
    let mut guess = Guess::default();
    while hi - lo > 1e-5 {
        let r = 0.5 * (lo + hi);
        let ik = robot.inverse(
            &IkInput {
                target: Target::Xy([r * c, r * s]),
                load_kg: options.load_kg,
                gravity: options.gravity,
                pretension_n: options.pretension_n,
            },
            &mut guess,
        );
        match ik {
            Ok(sol) if sol.reachable => lo = r,
            _ => {
                hi = r;
                guess = Guess::default();
            }
        }
    }
    lo
}

fn prepare<'a>(
    robot: &'a Robot,
    obstacles: &'a [Obstacle],
    start_m: [f64; 2],
    goal_m: [f64; 2],
    options: &PlanOptions,
) -> Result<Space<'a>, PlanError> {
    options.check()?;
    check_obstacles(obstacles)?;
    robot.validate().map_err(|source| PlanError::Solver {
        xy_mm: [f64::NAN, f64::NAN],
        source,
    })?;
    for (which, p) in [(Endpoint::Start, start_m), (Endpoint::Goal, goal_m)] {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(PlanError::BadOption {
                name: if which == Endpoint::Start {
                    "start x/y (m)"
                } else {
                    "goal x/y (m)"
                },
                value: if p[0].is_finite() { p[1] } else { p[0] },
                limit: "must be finite",
            });
        }
    }
    // The grid's extent: the largest reach over the six tendon half-sectors.
    let reach = (0..6)
        .map(|k| reach_m(robot, k as f64 * std::f64::consts::PI / 3.0, options))
        .fold(0.0, f64::max);
    let mut space = Space::new(robot, obstacles, *options, reach)?;
    for (which, p) in [(Endpoint::Start, start_m), (Endpoint::Goal, goal_m)] {
        let xy_mm = [p[0] * 1e3, p[1] * 1e3];
        let mut guess = Guess::default();
        let ik = robot
            .inverse(
                &IkInput {
                    target: Target::Xy(p),
                    load_kg: options.load_kg,
                    gravity: options.gravity,
                    pretension_n: options.pretension_n,
                },
                &mut guess,
            )
            .map_err(|source| PlanError::Solver { xy_mm, source })?;
        if !ik.reachable {
            return Err(PlanError::Unreachable {
                which,
                xy_mm,
                radius_mm: p[0].hypot(p[1]) * 1e3,
                reach_mm: reach_m(robot, p[1].atan2(p[0]), options) * 1e3,
                off_surface_mm: ik.distance_m * 1e3,
                tension_limited: ik.tension_limited,
            });
        }
        let mut guess = Guess::default();
        let config = space
            .solve(p, &mut guess, None)
            .map_err(|source| PlanError::Solver { xy_mm, source })?;
        if let Some(Config { clearance, .. }) = config {
            if let Some(k) = clearance.obstacle {
                if clearance.clearance_m < options.threshold_m() {
                    return Err(PlanError::EndpointBlocked {
                        which,
                        xy_mm,
                        obstacle: k,
                        name: obstacles[k].name.clone(),
                        clearance_mm: clearance.clearance_m * 1e3,
                        required_mm: options.threshold_m() * 1e3,
                        arc_length_mm: clearance.arc_length_m * 1e3,
                    });
                }
            }
        }
    }
    Ok(space)
}

fn polyline_length(points: &[[f64; 2]]) -> f64 {
    points.windows(2).map(|w| dist2(w[0], w[1])).sum()
}

fn stats(space: &Space, repairs: usize) -> PlanStats {
    let r = space.reach_m + space.opts.cell_m;
    let nodes_in_disc = (0..space.nodes.len())
        .filter(|&id| {
            let p = space.xy(id);
            p[0].hypot(p[1]) <= r
        })
        .count();
    PlanStats {
        nodes_evaluated: space.evaluated,
        nodes_in_disc,
        segment_checks: space.segment_checks,
        repairs,
        reach_m: space.reach_m,
    }
}

/// Finds why there is no path: the obstacle whose removal alone opens the shortest path (and
/// the first configuration on that path it blocks), else the obstacle blocking the largest
/// part of the straight line.
fn explain(space: &mut Space, start: [f64; 2], goal: [f64; 2], repairs: usize) -> PlanError {
    let threshold = space.opts.threshold_m();
    let mut best: Option<(f64, usize, [f64; 2])> = None;
    for k in 0..space.obstacles.len() {
        let mut search = GridSearch::new(space, start, goal, Some(k));
        let Some(found) = search.run(1.0) else {
            continue;
        };
        let pts: Vec<[f64; 2]> = found.ids.iter().map(|&id| search.point(id)).collect();
        let len = polyline_length(&pts);
        // Where k blocks: the node of that path closest to it.
        let n = space.obstacles.len();
        let at = found
            .ids
            .iter()
            .filter(|&&id| id != START && id != GOAL)
            .map(|&id| (space.clear[id * n + k], id))
            .filter(|(c, _)| *c < threshold)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, id)| space.xy(id))
            .unwrap_or(start);
        if best.is_none_or(|(l, _, _)| len < l) {
            best = Some((len, k, at));
        }
    }
    if let Some((_, k, at)) = best {
        return PlanError::NoPath {
            obstacle: k,
            name: space.obstacles[k].name.clone(),
            at_xy_mm: [at[0] * 1e3, at[1] * 1e3],
            reason: Blocking::Sole,
        };
    }
    // The straight line: which obstacle keeps the most of it from the threshold.
    let n = space.obstacles.len();
    let len = dist2(start, goal);
    let steps = ((len / space.opts.check_step_m).ceil() as usize).max(1);
    let mut counts = vec![0usize; n];
    let mut first = vec![None; n];
    let mut guess = Guess::default();
    let mut per = vec![0.0; n];
    for q in 0..=steps {
        let p = lerp2(start, goal, q as f64 / steps as f64);
        if let Ok(Some(_)) = space.solve(p, &mut guess, Some(&mut per)) {
            for k in 0..n {
                if per[k] < threshold {
                    counts[k] += 1;
                    first[k].get_or_insert(p);
                }
            }
        }
    }
    let top = (0..n).max_by_key(|&k| (counts[k], std::cmp::Reverse(k)));
    match top {
        Some(k) if counts[k] > 0 => {
            let at = first[k].unwrap_or(start);
            PlanError::NoPath {
                obstacle: k,
                name: space.obstacles[k].name.clone(),
                at_xy_mm: [at[0] * 1e3, at[1] * 1e3],
                reason: Blocking::StraightLine {
                    fraction: counts[k] as f64 / (steps + 1) as f64,
                },
            }
        }
        _ => PlanError::GridTooCoarse {
            cell_mm: space.opts.cell_m * 1e3,
            repairs,
        },
    }
}

/// The shortest path on the grid alone (start and goal joined to their nearby free nodes),
/// without smoothing: the reference a finer grid gives the planner's path. Every grid edge
/// between two free nodes counts as free.
pub fn grid_path(
    robot: &Robot,
    obstacles: &[Obstacle],
    start_m: [f64; 2],
    goal_m: [f64; 2],
    options: &PlanOptions,
    search: Search,
) -> Result<GridPath, PlanError> {
    let mut space = prepare(robot, obstacles, start_m, goal_m, options)?;
    let weight = match search {
        Search::AStar => 1.0,
        Search::Dijkstra => 0.0,
    };
    let mut s = GridSearch::new(&mut space, start_m, goal_m, None);
    let Some(found) = s.run(weight) else {
        return Err(explain(&mut space, start_m, goal_m, 0));
    };
    let points_m: Vec<[f64; 2]> = found.ids.iter().map(|&id| s.point(id)).collect();
    let length_m = polyline_length(&points_m);
    Ok(GridPath {
        points_m,
        length_m,
        stats: stats(&space, 0),
    })
}

/// Plans a clear path of the tip from `start_m` to `goal_m` (XY, base frame) and times it.
///
/// 1. Start and goal are refused when off the workspace ([`PlanError::Unreachable`], with
///    the reach in their direction) or when the body there is too close to an obstacle.
/// 2. The straight segment is tried first, checked at `check_step_m`.
/// 3. Otherwise A* on the grid of `cell_m` over the reachable disc; nodes are free when the
///    body keeps `margin_m + guard_m`. The path is shortened by line-of-sight smoothing: from
///    each corner, the farthest later path point whose segment passes the grid and then the
///    fine check. A grid edge that fails the fine check is removed and the search repeated.
/// 4. Every segment is timed rest-to-rest with the quintic s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ over
///    T = 1.875·D / v_max (its peak speed is v_max), sampled every `sample_period_s`; every
///    sample is solved again and its clearance recorded.
pub fn plan(
    robot: &Robot,
    obstacles: &[Obstacle],
    start_m: [f64; 2],
    goal_m: [f64; 2],
    options: &PlanOptions,
) -> Result<Plan, PlanError> {
    let mut space = prepare(robot, obstacles, start_m, goal_m, options)?;
    let mut repairs = 0;
    let (corners, grid_path_m) = if space.segment(start_m, goal_m, None).is_ok() {
        (vec![start_m, goal_m], vec![start_m, goal_m])
    } else {
        let mut banned = HashSet::new();
        loop {
            let mut s = GridSearch::new(&mut space, start_m, goal_m, None);
            s.banned = banned.clone();
            let Some(found) = s.run(1.0) else {
                return Err(explain(&mut space, start_m, goal_m, repairs));
            };
            let pts: Vec<[f64; 2]> = found.ids.iter().map(|&id| s.point(id)).collect();
            match smooth(&mut space, &found.ids, &pts) {
                Ok(corners) => break (corners, pts),
                Err((a, b)) => {
                    repairs += 1;
                    if repairs > options.max_repairs {
                        return Err(explain(&mut space, start_m, goal_m, repairs));
                    }
                    banned.insert((a, b));
                    banned.insert((b, a));
                }
            }
        }
    };
    let trajectory = time_path(&corners, options);
    // Solve every sample again: the feed-forward tensions and the clearance of the reference.
    let mut tensions_n = Vec::with_capacity(trajectory.points.len());
    let mut clearance_m = Vec::with_capacity(trajectory.points.len());
    let mut min_clearance = Clearance::NONE;
    let mut guess = Guess::default();
    for w in &trajectory.points {
        space.segment_checks += 1;
        let xy_mm = [w.xy_m[0] * 1e3, w.xy_m[1] * 1e3];
        let config = space
            .solve(w.xy_m, &mut guess, None)
            .map_err(|source| PlanError::Solver { xy_mm, source })?;
        let Some(config) = config else {
            return Err(PlanError::SampleUnreachable {
                xy_mm,
                radius_mm: w.xy_m[0].hypot(w.xy_m[1]) * 1e3,
                reach_mm: reach_m(robot, w.xy_m[1].atan2(w.xy_m[0]), options) * 1e3,
            });
        };
        if config.clearance.clearance_m < options.body.margin_m {
            return Err(PlanError::SampleTooClose {
                xy_mm,
                clearance_mm: config.clearance.clearance_m * 1e3,
                margin_mm: options.body.margin_m * 1e3,
            });
        }
        if config.clearance.clearance_m < min_clearance.clearance_m {
            min_clearance = config.clearance;
        }
        tensions_n.push(config.tensions_n);
        clearance_m.push(config.clearance.clearance_m);
    }
    Ok(Plan {
        length_m: polyline_length(&corners),
        trajectory,
        tensions_n,
        clearance_m,
        corners_m: corners,
        grid_path_m,
        min_clearance,
        stats: stats(&space, repairs),
    })
}

/// Line-of-sight smoothing of a grid path (`ids` START … GOAL, `pts` their positions): from
/// each corner the farthest later point whose segment passes the coarse and the fine check.
/// `Err((a, b))` names a grid edge that fails the fine check.
fn smooth(
    space: &mut Space,
    ids: &[usize],
    pts: &[[f64; 2]],
) -> Result<Vec<[f64; 2]>, (usize, usize)> {
    let m = pts.len() - 1;
    let mut corners = vec![pts[0]];
    let mut i = 0;
    while i < m {
        let mut next = None;
        for j in ((i + 1)..=m).rev() {
            let adjacent = j == i + 1;
            if !adjacent && !space.coarse(pts[i], pts[j]) {
                continue;
            }
            if space.segment(pts[i], pts[j], None).is_ok() {
                next = Some(j);
                break;
            }
            if adjacent {
                return Err((ids[i], ids[j]));
            }
        }
        let Some(j) = next else {
            return Err((ids[i], ids[i + 1]));
        };
        corners.push(pts[j]);
        i = j;
    }
    Ok(corners)
}

/// Peak speed of the quintic rest-to-rest profile over its mean speed.
const QUINTIC_PEAK: f64 = 1.875;

/// Times the polyline `corners` rest-to-rest on each segment with the quintic profile.
fn time_path(corners: &[[f64; 2]], options: &PlanOptions) -> Trajectory {
    let mut points = Vec::new();
    let mut t0 = 0.0;
    let push = |time_s: f64, xy_m: [f64; 2], points: &mut Vec<Waypoint>| {
        points.push(Waypoint {
            index: points.len(),
            time_s,
            xy_m,
            label: None,
        });
    };
    if let Some(&first) = corners.first() {
        push(0.0, first, &mut points);
    }
    for w in corners.windows(2) {
        let d = dist2(w[0], w[1]);
        if d <= 0.0 {
            continue;
        }
        let duration = QUINTIC_PEAK * d / options.max_speed_m_per_s;
        let n = ((duration / options.sample_period_s).ceil() as usize).max(1);
        for q in 1..=n {
            let tau = q as f64 / n as f64;
            let s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
            push(t0 + tau * duration, lerp2(w[0], w[1], s), &mut points);
        }
        t0 += duration;
    }
    Trajectory {
        name: "plan".to_string(),
        labels: Vec::new(),
        points,
    }
}

// ---------------------------------------------------------------------------------------------
// Small vector helpers
// ---------------------------------------------------------------------------------------------

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
fn lerp3(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [
        a[0] + t * (b[0] - a[0]),
        a[1] + t * (b[1] - a[1]),
        a[2] + t * (b[2] - a[2]),
    ]
}
/// The point at `t` from `a` to `b`, exactly `b` at `t` = 1 (so a path ends where asked).
fn lerp2(a: [f64; 2], b: [f64; 2], t: f64) -> [f64; 2] {
    if t >= 1.0 {
        return b;
    }
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}
fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}
