//! The plant's own check of its body against a scene's obstacles (issue #22): after every
//! rod solve, the smallest clearance of the true disk rod's body, and every penetration as a
//! collision with its time and place.
//!
//! The body is the backbone through the disk centres of the last rod solve (base plate to
//! tip disk, straight between neighbouring disks), inflated by the disks' radius
//! (`robot.disk_radius_m` of the plant configuration), sampled every
//! [`BODY_SAMPLE_SPACING_M`]. There is **no contact mechanics**: an obstacle the body enters
//! pushes nothing; the penetration is recorded and the rod goes on as if the obstacle were
//! not there. The shapes and their signed distances are the plant's own (it shares no code
//! with the controller's planner), in the plant's base frame, metres.

use serde::Serialize;

/// Largest spacing of the clearance samples along the backbone, m.
pub const BODY_SAMPLE_SPACING_M: f64 = 2e-3;

/// The solid of an obstacle, in the plant's base frame, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ObstacleShape {
    /// An axis-aligned box between two corners.
    Box {
        /// Corner with the smallest coordinates.
        min_m: [f64; 3],
        /// Corner with the largest coordinates.
        max_m: [f64; 3],
    },
    /// A solid cylinder with flat caps, its axis from `a_m` to `b_m`.
    Cylinder {
        /// Centre of one cap.
        a_m: [f64; 3],
        /// Centre of the other cap.
        b_m: [f64; 3],
        /// Radius.
        radius_m: f64,
    },
    /// The half-space behind a plane; the normal points into free space.
    HalfSpace {
        /// A point on the plane.
        point_m: [f64; 3],
        /// Normal toward free space (any length but zero).
        normal: [f64; 3],
    },
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

impl ObstacleShape {
    /// Signed distance from `p_m` to the surface, m: positive outside, negative inside.
    pub fn signed_distance_m(&self, p_m: [f64; 3]) -> f64 {
        match *self {
            ObstacleShape::Box { min_m, max_m } => {
                let mut outside2 = 0.0;
                let mut inside = f64::NEG_INFINITY;
                for k in 0..3 {
                    let q =
                        (p_m[k] - 0.5 * (min_m[k] + max_m[k])).abs() - 0.5 * (max_m[k] - min_m[k]);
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
            ObstacleShape::Cylinder { a_m, b_m, radius_m } => {
                let axis = sub(b_m, a_m);
                let len = norm(axis);
                let u = axis.map(|x| x / len);
                let ap = sub(p_m, a_m);
                let t = dot(ap, u);
                let radial = norm(sub(ap, u.map(|x| x * t))) - radius_m;
                let along = (-t).max(t - len);
                if radial <= 0.0 && along <= 0.0 {
                    radial.max(along)
                } else {
                    radial.max(0.0).hypot(along.max(0.0))
                }
            }
            ObstacleShape::HalfSpace { point_m, normal } => {
                dot(sub(p_m, point_m), normal) / norm(normal)
            }
        }
    }

    /// `Err` names the quantity and the rule when the shape is unusable.
    fn check(&self) -> Result<(), &'static str> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match *self {
            ObstacleShape::Box { min_m, max_m } => {
                if !(finite(&min_m) && finite(&max_m)) {
                    return Err("box corners must be finite");
                }
                if (0..3).any(|k| max_m[k] <= min_m[k]) {
                    return Err("box max_m must exceed min_m on every axis");
                }
            }
            ObstacleShape::Cylinder { a_m, b_m, radius_m } => {
                if !(finite(&a_m) && finite(&b_m) && radius_m.is_finite() && radius_m > 0.0) {
                    return Err("cylinder ends must be finite and its radius > 0");
                }
                if norm(sub(b_m, a_m)) <= 0.0 {
                    return Err("cylinder length must be > 0");
                }
            }
            ObstacleShape::HalfSpace { point_m, normal } => {
                if !(finite(&point_m) && finite(&normal)) || norm(normal) <= 1e-12 {
                    return Err("plane point and normal must be finite, the normal not zero");
                }
            }
        }
        Ok(())
    }
}

/// A named obstacle the plant checks its body against.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlantObstacle {
    /// Its name, in collisions.
    pub name: String,
    /// Its solid, plant base frame.
    pub shape: ObstacleShape,
}

impl PlantObstacle {
    /// `Err` names the rule an unusable shape breaks.
    pub fn check(&self) -> Result<(), &'static str> {
        self.shape.check()
    }
}

/// The smallest clearance of the body at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BodyClearance {
    /// Plant time, s.
    pub time_s: f64,
    /// Distance from the inflated body to the nearest obstacle, m (negative: penetration).
    pub clearance_m: f64,
    /// Index of that obstacle.
    pub obstacle: usize,
    /// Arc length of the backbone point, from the base, m.
    pub arc_length_m: f64,
    /// That backbone point, plant base frame, m.
    pub point_m: [f64; 3],
}

/// A penetration of the body into an obstacle, from its start until the body left it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Collision {
    /// Index of the obstacle.
    pub obstacle: usize,
    /// Its name.
    pub name: String,
    /// Plant time of the first step in contact, s.
    pub from_s: f64,
    /// Plant time of the last step in contact so far, s.
    pub until_s: f64,
    /// Deepest penetration in the episode, m (positive).
    pub depth_m: f64,
    /// The backbone point of the deepest penetration, plant base frame, m.
    pub point_m: [f64; 3],
    /// Its arc length from the base, m.
    pub arc_length_m: f64,
}

/// What the plant has seen of its body against the obstacles.
#[derive(Debug, Clone, Default)]
pub(crate) struct BodyWatch {
    pub(crate) obstacles: Vec<PlantObstacle>,
    pub(crate) now: Option<BodyClearance>,
    pub(crate) min: Option<BodyClearance>,
    pub(crate) collisions: Vec<Collision>,
    /// Index into `collisions` of the open episode of each obstacle.
    open: Vec<Option<usize>>,
}

impl BodyWatch {
    pub(crate) fn new(obstacles: Vec<PlantObstacle>) -> Self {
        let n = obstacles.len();
        Self {
            obstacles,
            open: vec![None; n],
            ..Self::default()
        }
    }

    /// Checks the backbone `points_m` (equally spaced in arc length over `length_m`, base to
    /// tip) inflated by `disk_radius_m`, and a ball of `payload_radius_m` (0: none) under the
    /// cup, its centre that far beyond the tip along the last segment, at plant time `time_s`.
    pub(crate) fn check(
        &mut self,
        points_m: &[[f64; 3]],
        length_m: f64,
        disk_radius_m: f64,
        payload_radius_m: f64,
        time_s: f64,
    ) {
        let n = self.obstacles.len();
        if n == 0 || points_m.is_empty() {
            return;
        }
        // Each obstacle's deepest sample now.
        let mut per: Vec<Option<BodyClearance>> = vec![None; n];
        let segments = points_m.len() - 1;
        let ds = if segments > 0 {
            length_m / segments as f64
        } else {
            0.0
        };
        let mut visit = |p: [f64; 3], s: f64, radius_m: f64| {
            for (k, o) in self.obstacles.iter().enumerate() {
                let c = o.shape.signed_distance_m(p) - radius_m;
                if per[k].is_none_or(|b| c < b.clearance_m) {
                    per[k] = Some(BodyClearance {
                        time_s,
                        clearance_m: c,
                        obstacle: k,
                        arc_length_m: s,
                        point_m: p,
                    });
                }
            }
        };
        for k in 0..segments {
            let (a, b) = (points_m[k], points_m[k + 1]);
            let m = ((norm(sub(b, a)) / BODY_SAMPLE_SPACING_M).ceil() as usize).clamp(1, 1000);
            for q in 0..m {
                let t = q as f64 / m as f64;
                visit(
                    [
                        a[0] + t * (b[0] - a[0]),
                        a[1] + t * (b[1] - a[1]),
                        a[2] + t * (b[2] - a[2]),
                    ],
                    (k as f64 + t) * ds,
                    disk_radius_m,
                );
            }
        }
        visit(points_m[segments], segments as f64 * ds, disk_radius_m);
        if payload_radius_m > 0.0 && segments > 0 {
            let tip = points_m[segments];
            let d = sub(tip, points_m[segments - 1]);
            let n = norm(d);
            if n > 0.0 {
                let centre = [0, 1, 2].map(|i| tip[i] + d[i] / n * payload_radius_m);
                visit(centre, length_m + payload_radius_m, payload_radius_m);
            }
        }
        let now = per
            .iter()
            .flatten()
            .copied()
            .min_by(|a, b| a.clearance_m.total_cmp(&b.clearance_m));
        self.now = now;
        if let Some(c) = now {
            if self.min.is_none_or(|m| c.clearance_m < m.clearance_m) {
                self.min = Some(c);
            }
        }
        for (k, c) in per.into_iter().enumerate() {
            let Some(c) = c else { continue };
            if c.clearance_m < 0.0 {
                match self.open[k] {
                    Some(i) => {
                        let e = &mut self.collisions[i];
                        e.until_s = time_s;
                        if -c.clearance_m > e.depth_m {
                            e.depth_m = -c.clearance_m;
                            e.point_m = c.point_m;
                            e.arc_length_m = c.arc_length_m;
                        }
                    }
                    None => {
                        self.open[k] = Some(self.collisions.len());
                        self.collisions.push(Collision {
                            obstacle: k,
                            name: self.obstacles[k].name.clone(),
                            from_s: time_s,
                            until_s: time_s,
                            depth_m: -c.clearance_m,
                            point_m: c.point_m,
                            arc_length_m: c.arc_length_m,
                        });
                    }
                }
            } else {
                self.open[k] = None;
            }
        }
    }
}
