//! Batches of FK / IK solves in parallel (rayon), without Python: the bindings call these
//! with the GIL released. A failed row keeps its error; it never stops the batch.
//!
//! Every row starts cold (`Guess::default()`), exactly like a single call, so a batch gives
//! bit for bit what a loop of single calls gives, whatever the thread count.

use rayon::prelude::*;
use smarod_cosserat::{
    Error, FkInput, FkSolution, Gravity, Guess, IkInput, IkSolution, Robot, Target, TendonMotion,
};

/// Rows handed to one rayon task: big enough that scheduling costs nothing next to a solve.
const MIN_ROWS_PER_TASK: usize = 64;

/// Status codes of a batch row (mirrored by `smarod.Status` in Python).
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Solved.
    Ok = 0,
    /// Newton/LM did not reach the tolerance.
    NotConverged = 1,
    /// The Jacobian of the shooting problem was singular.
    SingularJacobian = 2,
    /// An input of the row was NaN or infinite.
    NonFinite = 3,
    /// A tension was negative or above the SMA spring's limit.
    TensionOutOfRange = 4,
    /// The load was negative or above the load cells' range.
    LoadOutOfRange = 5,
    /// The gravity vector was not a unit vector.
    GravityNotUnit = 6,
    /// The IK target lies off the reachable surface and no nearest point was found.
    TargetUnreachable = 7,
    /// A robot parameter was outside its physical range.
    InvalidParameter = 8,
    /// Any other error of the rod model.
    Other = 255,
}

impl Status {
    /// Every status with its Python name (`smarod.Status`), in code order.
    pub const ALL: [(Status, &'static str); 10] = [
        (Status::Ok, "OK"),
        (Status::NotConverged, "NOT_CONVERGED"),
        (Status::SingularJacobian, "SINGULAR_JACOBIAN"),
        (Status::NonFinite, "NON_FINITE"),
        (Status::TensionOutOfRange, "TENSION_OUT_OF_RANGE"),
        (Status::LoadOutOfRange, "LOAD_OUT_OF_RANGE"),
        (Status::GravityNotUnit, "GRAVITY_NOT_UNIT"),
        (Status::TargetUnreachable, "TARGET_UNREACHABLE"),
        (Status::InvalidParameter, "INVALID_PARAMETER"),
        (Status::Other, "OTHER"),
    ];

    /// The status of a solve that failed with `error`.
    pub fn of(error: &Error) -> Self {
        match error {
            Error::NotConverged { .. } => Status::NotConverged,
            Error::SingularJacobian => Status::SingularJacobian,
            Error::NonFinite { .. } => Status::NonFinite,
            Error::TensionOutOfRange { .. } => Status::TensionOutOfRange,
            Error::LoadOutOfRange { .. } => Status::LoadOutOfRange,
            Error::GravityNotUnit { .. } => Status::GravityNotUnit,
            Error::TargetUnreachable { .. } => Status::TargetUnreachable,
            Error::InvalidParameter { .. } => Status::InvalidParameter,
            _ => Status::Other,
        }
    }
}

/// What a batch keeps of one FK solve (the full backbone of 10^5 rows would not fit a cache).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FkRow {
    /// Tip position, metres, base frame.
    pub tip_position_m: [f64; 3],
    /// Angle between the base and tip tangents.
    pub bend_angle_rad: f64,
    /// Norm of the shooting residual.
    pub residual: f64,
    /// Newton iterations.
    pub iterations: u32,
}

impl From<&FkSolution> for FkRow {
    fn from(s: &FkSolution) -> Self {
        FkRow {
            tip_position_m: s.tip_position_m,
            bend_angle_rad: s.bend_angle_rad,
            residual: s.residual,
            iterations: s.iterations,
        }
    }
}

/// What a batch keeps of one IK solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkRow {
    /// Load-cell tensions (friction undone).
    pub tensions_n: [f64; 3],
    /// Tip position reached, metres.
    pub tip_position_m: [f64; 3],
    /// Whether the target was reached with tensions in range.
    pub reachable: bool,
    /// Whether a tension would exceed the spring's limit.
    pub tension_limited: bool,
    /// Distance from the target to the tip reached, metres.
    pub distance_m: f64,
    /// Norm of the shooting residual.
    pub residual: f64,
    /// Newton iterations.
    pub iterations: u32,
}

impl From<&IkSolution> for IkRow {
    fn from(s: &IkSolution) -> Self {
        IkRow {
            tensions_n: s.tensions_n,
            tip_position_m: s.tip_position_m,
            reachable: s.reachable,
            tension_limited: s.tension_limited,
            distance_m: s.distance_m,
            residual: s.residual,
            iterations: s.iterations,
        }
    }
}

/// Per-row loads: one for all rows, or one per row.
#[derive(Debug, Clone, Copy)]
pub enum Loads<'a> {
    /// The same carried mass for every row, kg.
    Same(f64),
    /// One carried mass per row, kg.
    PerRow(&'a [f64]),
}

impl Loads<'_> {
    fn get(&self, row: usize) -> f64 {
        match self {
            Loads::Same(kg) => *kg,
            Loads::PerRow(kgs) => kgs.get(row).copied().unwrap_or(f64::NAN),
        }
    }
}

/// Rows of one warm-started run: fixed, so the answers do not depend on the thread count.
pub const WARM_CHUNK_ROWS: usize = 256;

/// How the rows of a batch start their solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// Every row from the straight rod, exactly like a single call.
    Cold,
    /// Each run of [`WARM_CHUNK_ROWS`] rows in order, every row from the previous row's
    /// answer (as the control loop does); a failed row restarts the next one cold. For rows
    /// that follow a path this is about twice as fast; the answers agree with cold ones to
    /// the solver's tolerance, not bit for bit.
    Warm,
}

/// Solves `rows` with `solve`, in parallel, in row order, starting each as `start` says.
fn run_rows<I: Sync, O: Send>(
    rows: &[I],
    start: Start,
    solve: impl Fn(usize, &I, &mut Guess) -> Result<O, Error> + Sync,
) -> Vec<Result<O, Error>> {
    match start {
        Start::Cold => rows
            .par_iter()
            .with_min_len(MIN_ROWS_PER_TASK)
            .enumerate()
            .map(|(row, input)| solve(row, input, &mut Guess::default()))
            .collect(),
        Start::Warm => {
            let runs: Vec<Vec<Result<O, Error>>> = rows
                .par_chunks(WARM_CHUNK_ROWS)
                .enumerate()
                .map(|(chunk, inputs)| {
                    let mut guess = Guess::default();
                    inputs
                        .iter()
                        .enumerate()
                        .map(|(k, input)| {
                            let r = solve(chunk * WARM_CHUNK_ROWS + k, input, &mut guess);
                            if r.is_err() {
                                guess = Guess::default();
                            }
                            r
                        })
                        .collect()
                })
                .collect();
            runs.into_iter().flatten().collect()
        }
    }
}

/// Forward kinematics of every row of `tensions_n`, in parallel, in row order.
pub fn forward_rows(
    robot: &Robot,
    tensions_n: &[[f64; 3]],
    loads: Loads<'_>,
    gravity: Gravity,
    motion: [TendonMotion; 3],
    start: Start,
) -> Vec<Result<FkRow, Error>> {
    run_rows(tensions_n, start, |row, t, guess| {
        let input = FkInput {
            tensions_n: *t,
            load_kg: loads.get(row),
            gravity,
            motion,
        };
        robot.forward(&input, guess).map(|s| FkRow::from(&s))
    })
}

/// Inverse kinematics of every target (metres), in parallel, in row order.
pub fn inverse_rows(
    robot: &Robot,
    targets: &[Target],
    loads: Loads<'_>,
    gravity: Gravity,
    pretension_n: f64,
    start: Start,
) -> Vec<Result<IkRow, Error>> {
    run_rows(targets, start, |row, target, guess| {
        let input = IkInput {
            target: *target,
            load_kg: loads.get(row),
            gravity,
            pretension_n,
        };
        robot.inverse(&input, guess).map(|s| IkRow::from(&s))
    })
}

/// Tension rows that span the reachable surface: for each of the three sectors (tendons
/// i and i+1 pulled, the third slack), a `grid` × `grid` lattice of both tensions over
/// [0, max_tension_n]. Row order: sector, then the first tendon's tension, then the second's.
pub fn workspace_tensions(grid: usize, max_tension_n: f64) -> Vec<[f64; 3]> {
    let step = if grid > 1 {
        max_tension_n / (grid - 1) as f64
    } else {
        0.0
    };
    let mut rows = Vec::with_capacity(3 * grid * grid);
    for sector in 0..3 {
        for a in 0..grid {
            for b in 0..grid {
                let mut t = [0.0; 3];
                t[sector] = a as f64 * step;
                t[(sector + 1) % 3] = b as f64 * step;
                rows.push(t);
            }
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_fk(t: [f64; 3], load_kg: f64) -> Result<FkSolution, Error> {
        let input = FkInput {
            load_kg,
            ..FkInput::new(t)
        };
        Robot::paper().forward(&input, &mut Guess::default())
    }

    #[test]
    fn forward_batch_equals_a_loop_of_single_solves() {
        let robot = Robot::paper();
        let rows: Vec<[f64; 3]> = (0..200)
            .map(|i| {
                let x = i as f64;
                [(x * 0.37) % 3.0, (x * 0.11) % 2.0, (x * 0.23) % 1.5]
            })
            .collect();
        let loads: Vec<f64> = (0..200).map(|i| (i % 5) as f64 * 0.004).collect();
        let batch = forward_rows(
            &robot,
            &rows,
            Loads::PerRow(&loads),
            Gravity::HANGING,
            [TendonMotion::PullIn; 3],
            Start::Cold,
        );
        assert_eq!(batch.len(), rows.len());
        for ((t, kg), got) in rows.iter().zip(&loads).zip(&batch) {
            let single = paper_fk(*t, *kg).map(|s| FkRow::from(&s));
            assert_eq!(&single, got, "row with tensions {t:?}, load {kg} kg");
        }
    }

    #[test]
    fn a_bad_row_fails_alone() {
        let rows = [
            [1.0, 0.0, 0.0],
            [f64::NAN, 0.0, 0.0],
            [9.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let batch = forward_rows(
            &Robot::paper(),
            &rows,
            Loads::Same(0.0),
            Gravity::HANGING,
            [TendonMotion::PullIn; 3],
            Start::Warm,
        );
        assert!(batch[0].is_ok() && batch[3].is_ok());
        let codes: Vec<Status> = batch[1..3]
            .iter()
            .map(|r| Status::of(r.as_ref().unwrap_err()))
            .collect();
        assert_eq!(codes, [Status::NonFinite, Status::TensionOutOfRange]);
    }

    #[test]
    fn warm_rows_agree_with_cold_rows_to_the_solver_tolerance() {
        let robot = Robot::paper();
        // A path: neighbouring rows are close, as in a trajectory (600 rows: three chunks).
        let rows: Vec<[f64; 3]> = (0..600)
            .map(|i| {
                let a = i as f64 * 0.01;
                [1.5 + a.sin(), 1.0 + 0.8 * a.cos(), 0.0]
            })
            .collect();
        let run = |start| {
            forward_rows(
                &robot,
                &rows,
                Loads::Same(0.01),
                Gravity::HANGING,
                [TendonMotion::PullIn; 3],
                start,
            )
        };
        let (cold, warm) = (run(Start::Cold), run(Start::Warm));
        let mut fewer = 0;
        for (c, w) in cold.iter().zip(&warm) {
            let (c, w) = (c.as_ref().unwrap(), w.as_ref().unwrap());
            for k in 0..3 {
                assert!((c.tip_position_m[k] - w.tip_position_m[k]).abs() < 1e-9);
            }
            fewer += usize::from(w.iterations < c.iterations);
        }
        assert!(
            fewer > rows.len() / 2,
            "warm starts saved iterations on {fewer} rows"
        );
        // Deterministic: the chunks do not depend on the thread count.
        assert_eq!(run(Start::Warm), warm);
    }

    #[test]
    fn workspace_grid_covers_three_sectors_up_to_the_limit() {
        let rows = workspace_tensions(3, 7.0);
        assert_eq!(rows.len(), 27);
        assert_eq!(rows[8], [7.0, 7.0, 0.0]);
        assert_eq!(rows[9 + 5], [0.0, 3.5, 7.0]);
        assert_eq!(rows[18 + 7], [3.5, 0.0, 7.0]);
        assert!(rows.iter().all(|t| t.contains(&0.0)));
    }
}
