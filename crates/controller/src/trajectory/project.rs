//! Projection of a planar trajectory onto the robot's workspace surface, before the run.

use super::Trajectory;
use smarod_cosserat::{Gravity, Guess, IkInput, Robot, Target};

/// What the inverse kinematics assumes while projecting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectionOptions {
    /// Carried mass, kg.
    pub load_kg: f64,
    /// Gravity direction in the base frame.
    pub gravity: Gravity,
    /// Pretension added to all three tendons, N.
    pub pretension_n: f64,
}

impl Default for ProjectionOptions {
    fn default() -> Self {
        Self {
            load_kg: 0.0,
            gravity: Gravity::HANGING,
            pretension_n: 0.0,
        }
    }
}

/// A point the robot cannot reach.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnreachablePoint {
    /// Index of the point in the drawing (0-based; for a CSV file, the n-th data line).
    pub index: usize,
    /// Its XY position, millimetres.
    pub xy_mm: [f64; 2],
    /// Distance from the target to the nearest reachable point, millimetres.
    pub distance_mm: f64,
    /// True when the point is in reach of the rod but needs a tension above the springs'
    /// limit.
    pub tension_limited: bool,
}

/// Why a trajectory was refused before the run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProjectionError {
    /// Some points lie outside the workspace (all of them are listed in `points`).
    #[error("{}", unreachable_message(points, *total))]
    Unreachable {
        /// Every unreachable point, in trajectory order.
        points: Vec<UnreachablePoint>,
        /// Number of points in the drawing.
        total: usize,
    },
    /// The inverse kinematics failed at a point for another reason.
    #[error("inverse kinematics failed at point {index} ({:.2}, {:.2}) mm: {source}", xy_mm[0], xy_mm[1])]
    Solver {
        /// Index of the waypoint.
        index: usize,
        /// Its XY position, millimetres.
        xy_mm: [f64; 2],
        /// The solver's error.
        source: smarod_cosserat::Error,
    },
    /// The trajectory has no points.
    #[error("the trajectory has no points")]
    Empty,
}

fn unreachable_message(points: &[UnreachablePoint], total: usize) -> String {
    const SHOWN: usize = 5;
    let list: Vec<String> = points
        .iter()
        .take(SHOWN)
        .map(|p| {
            let why = if p.tension_limited {
                format!("needs more than {} N", smarod_cosserat::MAX_TENSION_N)
            } else {
                format!("{:.2} mm outside", p.distance_mm)
            };
            format!(
                "#{} at ({:.2}, {:.2}) mm, {why}",
                p.index, p.xy_mm[0], p.xy_mm[1]
            )
        })
        .collect();
    let more = if points.len() > SHOWN {
        format!(" and {} more", points.len() - SHOWN)
    } else {
        String::new()
    };
    format!(
        "{} of {total} trajectory points are outside the workspace: {}{more}",
        points.len(),
        list.join("; ")
    )
}

/// A trajectory whose every point has been solved by the inverse kinematics.
#[derive(Debug, Clone, PartialEq)]
pub struct ProjectedTrajectory {
    /// The timed planar trajectory.
    pub trajectory: Trajectory,
    /// Tip position of each waypoint on the workspace surface (base frame, metres).
    pub tips_m: Vec<[f64; 3]>,
    /// Load-cell tensions of each waypoint, newtons (feed-forward for the loop).
    pub tensions_n: Vec<[f64; 3]>,
    /// The options it was projected with.
    pub options: ProjectionOptions,
}

/// Solves the inverse kinematics of every waypoint (warm-started along the path) and refuses
/// the trajectory, listing every unreachable point with its index and coordinates, when any
/// point is off the workspace.
pub fn project(
    trajectory: &Trajectory,
    robot: &Robot,
    options: &ProjectionOptions,
) -> Result<ProjectedTrajectory, ProjectionError> {
    if trajectory.points.is_empty() {
        return Err(ProjectionError::Empty);
    }
    let mut guess = Guess::default();
    let mut tips_m = Vec::with_capacity(trajectory.points.len());
    let mut tensions_n = Vec::with_capacity(trajectory.points.len());
    let mut unreachable = Vec::new();
    for (k, p) in trajectory.points.iter().enumerate() {
        let index = p.index;
        // A corner held for a dwell repeats the previous point: same answer.
        if k > 0 && trajectory.points[k - 1].index == index {
            if let (Some(&tip), Some(&t)) = (tips_m.last(), tensions_n.last()) {
                tips_m.push(tip);
                tensions_n.push(t);
            }
            continue;
        }
        let xy_mm = [p.xy_m[0] * 1e3, p.xy_m[1] * 1e3];
        let input = IkInput {
            target: Target::Xy(p.xy_m),
            load_kg: options.load_kg,
            gravity: options.gravity,
            pretension_n: options.pretension_n,
        };
        let mut answer = robot.inverse(&input, &mut guess);
        if !matches!(answer, Ok(ref sol) if sol.reachable) && k > 0 {
            // A warm start can end a hair off the surface (0.01 mm, seen where a planned path
            // turns back at a corner): the same point from a cold start before calling it
            // unreachable.
            let mut cold = Guess::default();
            if let Ok(sol) = robot.inverse(&input, &mut cold) {
                if sol.reachable {
                    guess = cold;
                    answer = Ok(sol);
                }
            }
        }
        match answer {
            Ok(sol) if sol.reachable => {
                tips_m.push(sol.tip_position_m);
                tensions_n.push(sol.tensions_n);
            }
            Ok(sol) => {
                unreachable.push(UnreachablePoint {
                    index,
                    xy_mm,
                    distance_mm: sol.distance_m * 1e3,
                    tension_limited: sol.tension_limited,
                });
                // A cold start for the next point: the nearest-point answer may sit on the
                // workspace's rim, a poor start for a reachable neighbour.
                guess = Guess::default();
            }
            Err(smarod_cosserat::Error::TargetUnreachable { distance_m }) => {
                unreachable.push(UnreachablePoint {
                    index,
                    xy_mm,
                    distance_mm: distance_m * 1e3,
                    tension_limited: false,
                });
                guess = Guess::default();
            }
            Err(source) => {
                return Err(ProjectionError::Solver {
                    index,
                    xy_mm,
                    source,
                });
            }
        }
    }
    if !unreachable.is_empty() {
        return Err(ProjectionError::Unreachable {
            points: unreachable,
            total: trajectory.drawing_points(),
        });
    }
    Ok(ProjectedTrajectory {
        trajectory: trajectory.clone(),
        tips_m,
        tensions_n,
        options: *options,
    })
}
