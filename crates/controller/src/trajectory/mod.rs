//! Reference trajectories for the tracking loop.
//!
//! A [`Drawing`] is a planar polyline in the XOY plane of the base frame (metres), with an
//! optional label per point (the letter it belongs to; `None` for pen-up moves). It comes from
//! a built-in shape ([`Drawing::builtin`]) or a CSV file ([`Drawing::from_csv`]).
//! [`Drawing::timed`] time-parametrises it with a maximum tip speed suited to SMA springs,
//! giving a [`Trajectory`]; [`project`] solves the inverse kinematics of every point before
//! the run, which puts each point on the robot's workspace surface and refuses the trajectory
//! with the index and coordinates of every unreachable point.
//!
//! ```
//! use smarod_controller::trajectory::{Drawing, Timing};
//! let heart = Drawing::builtin("heart").unwrap();
//! assert_eq!(heart.points.len(), 1742);
//! // The default timing (0.8 mm/s, 3 mm ease-in, 1 s at each cusp) draws it in 167.6 s.
//! let trajectory = heart.timed(&Timing::default()).unwrap();
//! assert!((trajectory.duration_s() - 167.6).abs() < 0.1);
//! ```

mod csv;
mod project;
mod shapes;

pub use project::{
    ProjectedTrajectory, ProjectionError, ProjectionOptions, UnreachablePoint, project,
};
pub use shapes::BUILTIN_NAMES;

/// Why a drawing or trajectory was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// No built-in drawing has this name.
    #[error("unknown trajectory '{name}': expected one of {expected} or a CSV file")]
    UnknownName {
        /// The name asked for.
        name: String,
        /// The built-in names, comma separated.
        expected: String,
    },
    /// A line of a CSV file could not be used.
    #[error("line {line}: {message}")]
    Csv {
        /// 1-based line number in the file.
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// The file could not be read.
    #[error("cannot read '{path}': {message}")]
    Io {
        /// The path.
        path: String,
        /// The operating system's message.
        message: String,
    },
    /// A drawing needs at least one point.
    #[error("the drawing '{name}' has no points")]
    Empty {
        /// The drawing's name.
        name: String,
    },
    /// A timing parameter is out of range.
    #[error("{name} = {value} is out of range: {limit}")]
    BadTiming {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range, in words.
        limit: &'static str,
    },
}

/// One point of a planar drawing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawPoint {
    /// Position in the XOY plane of the base frame, metres.
    pub xy_m: [f64; 2],
    /// Index into [`Drawing::labels`] of the letter or part this point belongs to; `None` for
    /// a pen-up move (between letters), which counts for the whole trajectory but for no letter.
    pub label: Option<usize>,
}

/// A planar drawing in the XOY plane, not yet timed.
#[derive(Debug, Clone, PartialEq)]
pub struct Drawing {
    /// Name (`heart`, `whut`, a file name).
    pub name: String,
    /// Names of the labelled parts (`["W", "H", "U", "T"]` for `whut`).
    pub labels: Vec<String>,
    /// The points, in drawing order.
    pub points: Vec<DrawPoint>,
    /// Times of the points, seconds from the start, when the source gave them (CSV `t_s`).
    pub times_s: Option<Vec<f64>>,
}

/// How a drawing is time-parametrised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Maximum tip speed along the drawing, m/s. SMA springs cool with a time constant of
    /// 10–20 s, so the default 0.8 mm/s gives the 1,742-point heart about 2.3 minutes.
    pub max_speed_m_per_s: f64,
    /// Extra time spent at a corner (a turn sharper than `corner_angle_rad`), seconds, so the
    /// slow springs can catch up before the path changes direction.
    pub corner_dwell_s: f64,
    /// Turn angle from which a point counts as a corner, radians.
    pub corner_angle_rad: f64,
    /// Length of path at the start over which the speed ramps up from a fifth of the
    /// maximum, m (0: start at full speed). The springs leave the lead-in hold in their
    /// friction's stuck state; a gentle start keeps the tip from falling behind.
    pub ease_in_m: f64,
}

/// The defaults are what `smarod track` runs (0.8 mm/s, 1 s at each corner, 3 mm ease-in).
impl Default for Timing {
    fn default() -> Self {
        Self {
            max_speed_m_per_s: 0.8e-3,
            corner_dwell_s: 1.0,
            corner_angle_rad: 60f64.to_radians(),
            ease_in_m: 3e-3,
        }
    }
}

/// One timed reference point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// Index of the drawing point it comes from (a corner with a dwell appears twice, with
    /// the same index).
    pub index: usize,
    /// Time from the start of the trajectory, seconds.
    pub time_s: f64,
    /// Position in the XOY plane of the base frame, metres.
    pub xy_m: [f64; 2],
    /// Label index, as in [`DrawPoint::label`].
    pub label: Option<usize>,
}

/// A timed planar trajectory: waypoints with non-decreasing times.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Name of the drawing it came from.
    pub name: String,
    /// Names of the labelled parts.
    pub labels: Vec<String>,
    /// The waypoints, times non-decreasing, the first at 0 s.
    pub points: Vec<Waypoint>,
}

impl Drawing {
    /// A built-in drawing by name: one of [`BUILTIN_NAMES`] (case-insensitive).
    pub fn builtin(name: &str) -> Result<Drawing, TrajectoryError> {
        shapes::builtin(name)
    }

    /// Parses a CSV of `x_mm,y_mm[,t_s]` (header line optional, `#` comments and blank lines
    /// skipped). `name` names the drawing.
    pub fn from_csv(name: &str, text: &str) -> Result<Drawing, TrajectoryError> {
        csv::parse(name, text)
    }

    /// Reads a CSV file, see [`Drawing::from_csv`].
    pub fn from_csv_file(path: &std::path::Path) -> Result<Drawing, TrajectoryError> {
        let text = std::fs::read_to_string(path).map_err(|e| TrajectoryError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| path.display().to_string());
        csv::parse(&name, &text)
    }

    /// A built-in name, or else a CSV file path.
    pub fn from_name_or_file(name_or_path: &str) -> Result<Drawing, TrajectoryError> {
        if BUILTIN_NAMES.contains(&name_or_path.to_ascii_lowercase().as_str()) {
            return Drawing::builtin(name_or_path);
        }
        let path = std::path::Path::new(name_or_path);
        if path.exists() {
            return Drawing::from_csv_file(path);
        }
        Drawing::builtin(name_or_path)
    }

    /// Path length of the drawing, metres.
    pub fn length_m(&self) -> f64 {
        self.points
            .windows(2)
            .map(|w| distance(w[0].xy_m, w[1].xy_m))
            .sum()
    }

    /// Times the drawing: the times it carries (CSV `t_s`), or else constant speed
    /// `timing.max_speed_m_per_s` along the path, holding `corner_dwell_s` at every corner
    /// (the corner point then appears twice in the trajectory: on arrival and on departure).
    pub fn timed(&self, timing: &Timing) -> Result<Trajectory, TrajectoryError> {
        if self.points.is_empty() {
            return Err(TrajectoryError::Empty {
                name: self.name.clone(),
            });
        }
        let waypoint = |index: usize, p: &DrawPoint, time_s: f64| Waypoint {
            index,
            time_s,
            xy_m: p.xy_m,
            label: p.label,
        };
        let points = match &self.times_s {
            Some(times) => {
                let t0 = times.first().copied().unwrap_or(0.0);
                self.points
                    .iter()
                    .zip(times)
                    .enumerate()
                    .map(|(i, (p, t))| waypoint(i, p, t - t0))
                    .collect()
            }
            None => {
                timing.check()?;
                let pts = &self.points;
                let mut out = Vec::with_capacity(pts.len() + 16);
                let mut t = 0.0;
                let mut along_m = 0.0;
                out.push(waypoint(0, &pts[0], t));
                for i in 1..pts.len() {
                    let step_m = distance(pts[i - 1].xy_m, pts[i].xy_m);
                    let ease = if timing.ease_in_m > 0.0 {
                        ((along_m + 0.5 * step_m) / timing.ease_in_m).clamp(0.2, 1.0)
                    } else {
                        1.0
                    };
                    along_m += step_m;
                    t += step_m / (timing.max_speed_m_per_s * ease);
                    out.push(waypoint(i, &pts[i], t));
                    if timing.corner_dwell_s > 0.0
                        && i + 1 < pts.len()
                        && is_corner(pts, i, timing.corner_angle_rad)
                    {
                        t += timing.corner_dwell_s;
                        out.push(waypoint(i, &pts[i], t));
                    }
                }
                out
            }
        };
        Ok(Trajectory {
            name: self.name.clone(),
            labels: self.labels.clone(),
            points,
        })
    }
}

impl Timing {
    fn check(&self) -> Result<(), TrajectoryError> {
        let v = self.max_speed_m_per_s;
        if !(v.is_finite() && v > 0.0 && v <= 0.1) {
            return Err(TrajectoryError::BadTiming {
                name: "max tip speed (m/s)",
                value: v,
                limit: "must be > 0 and <= 0.1 m/s",
            });
        }
        if !(self.corner_dwell_s.is_finite() && (0.0..=60.0).contains(&self.corner_dwell_s)) {
            return Err(TrajectoryError::BadTiming {
                name: "corner dwell (s)",
                value: self.corner_dwell_s,
                limit: "must be in [0, 60] s",
            });
        }
        if !(self.ease_in_m.is_finite() && self.ease_in_m >= 0.0) {
            return Err(TrajectoryError::BadTiming {
                name: "ease-in length (m)",
                value: self.ease_in_m,
                limit: "must be >= 0 m",
            });
        }
        if !(self.corner_angle_rad.is_finite() && self.corner_angle_rad >= 0.0) {
            return Err(TrajectoryError::BadTiming {
                name: "corner angle (rad)",
                value: self.corner_angle_rad,
                limit: "must be >= 0",
            });
        }
        Ok(())
    }
}

/// True when the path turns at point `i` by more than `angle_rad`.
fn is_corner(pts: &[DrawPoint], i: usize, angle_rad: f64) -> bool {
    let a = pts[i - 1].xy_m;
    let b = pts[i].xy_m;
    let c = pts[i + 1].xy_m;
    let u = [b[0] - a[0], b[1] - a[1]];
    let w = [c[0] - b[0], c[1] - b[1]];
    let nu = u[0].hypot(u[1]);
    let nw = w[0].hypot(w[1]);
    if nu <= 0.0 || nw <= 0.0 {
        return false;
    }
    let cos = ((u[0] * w[0] + u[1] * w[1]) / (nu * nw)).clamp(-1.0, 1.0);
    cos.acos() > angle_rad
}

pub(crate) fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// A reference sample of a trajectory at some time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Position in the XOY plane, metres (linear between waypoints).
    pub xy_m: [f64; 2],
    /// Label of the waypoint at or before the time.
    pub label: Option<usize>,
    /// Index of the waypoint at or before the time.
    pub index: usize,
    /// How far the time is from waypoint `index` to the next one, in [0, 1].
    pub fraction: f64,
}

impl Trajectory {
    /// Time of the last waypoint, seconds.
    pub fn duration_s(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.time_s)
    }

    /// The reference at `time_s`: the first point before the start, the last after the end,
    /// linear in between.
    pub fn sample(&self, time_s: f64) -> Sample {
        let pts = &self.points;
        let Some(first) = pts.first() else {
            return Sample {
                xy_m: [0.0, 0.0],
                label: None,
                index: 0,
                fraction: 0.0,
            };
        };
        if time_s <= first.time_s {
            return Sample {
                xy_m: first.xy_m,
                label: first.label,
                index: 0,
                fraction: 0.0,
            };
        }
        // Index of the last waypoint with time <= time_s.
        let i = pts
            .partition_point(|p| p.time_s <= time_s)
            .saturating_sub(1);
        let a = pts[i];
        let Some(b) = pts.get(i + 1) else {
            return Sample {
                xy_m: a.xy_m,
                label: a.label,
                index: i,
                fraction: 0.0,
            };
        };
        let span = b.time_s - a.time_s;
        let f = if span > 0.0 {
            ((time_s - a.time_s) / span).clamp(0.0, 1.0)
        } else {
            1.0
        };
        Sample {
            xy_m: [
                a.xy_m[0] + f * (b.xy_m[0] - a.xy_m[0]),
                a.xy_m[1] + f * (b.xy_m[1] - a.xy_m[1]),
            ],
            label: a.label,
            index: i,
            fraction: f,
        }
    }

    /// Number of drawing points (waypoints less the repeated corners).
    pub fn drawing_points(&self) -> usize {
        self.points.last().map_or(0, |p| p.index + 1)
    }

    /// Highest speed between two waypoints, m/s.
    pub fn max_speed_m_per_s(&self) -> f64 {
        self.points
            .windows(2)
            .filter(|w| w[1].time_s > w[0].time_s)
            .map(|w| distance(w[0].xy_m, w[1].xy_m) / (w[1].time_s - w[0].time_s))
            .fold(0.0, f64::max)
    }
}
