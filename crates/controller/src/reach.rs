//! The load's consequences for the drawing, kept current: which reference points the robot
//! can still reach with the load the loop uses, what it tracks instead of one it cannot, and
//! when the load is more than the springs can hold anywhere on the drawing.
//!
//! A point is out of reach when the inverse kinematics at the current load cannot put the tip
//! there with every load-cell tension within the springs' limit ([`Robot::max_tension_n`],
//! the model's) — for the hanging robot, a heavier load needs more tendon moment for the same
//! bend. The loop then tracks the reachable point nearest the target on the line from the rest
//! pose (the tip with every tendon at the pretension) to it: the largest fraction of the way
//! whose solution is in range, found by bisection ([`BISECTION_STEPS`]). On a workspace
//! bounded by a round tension limit that is the nearest reachable point; near a corner of the
//! three tendons' limits it is the nearest on that line, a little farther.
//!
//! Every stretch of cycles the loop spent on such stand-ins is one [`UnreachableSegment`]:
//! when, the load, the reference point farthest out and its stand-in.
//!
//! The springs' limit: each time the load used has moved by [`LOAD_CHECK_KG`] since the last
//! check (and at the first cycle), up to [`CHECK_POINTS`] points spread over the drawing are
//! solved at it; when none is in reach, no part of the drawing can be held with that load and
//! the run stops ([`BeyondSprings`]).

use smarod_cosserat::{
    Error, FkInput, Gravity, Guess, IkInput, IkSolution, Robot, Target, TendonMotion,
};

/// Bisection steps between the rest pose and a target out of reach: the stand-in lies within
/// 2⁻¹⁰ of the way of the workspace's edge (0.03 mm on a 30 mm line).
pub const BISECTION_STEPS: u32 = 10;
/// How far the load used moves before the drawing is checked again, kg (1 g).
pub const LOAD_CHECK_KG: f64 = 1e-3;
/// Points of the drawing solved in a check (evenly spread; every point of a shorter drawing).
pub const CHECK_POINTS: usize = 100;

/// A stretch of cycles whose reference was out of reach, and what the loop tracked instead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnreachableSegment {
    /// First cycle out of reach, plant time since the start of the run, s.
    pub start_s: f64,
    /// Last cycle out of reach, s.
    pub end_s: f64,
    /// Cycles in it.
    pub cycles: u64,
    /// The largest load the loop used in it, kg.
    pub load_kg: f64,
    /// The reference point (XY, m) farthest from its stand-in.
    pub reference_m: [f64; 2],
    /// Its stand-in, the reachable point tracked (XY, m).
    pub tracked_m: [f64; 2],
    /// Their distance, m: the largest shortfall of the segment.
    pub shortfall_m: f64,
    /// True when a tension limit (not the rod's length) bounded a point of it.
    pub tension_limited: bool,
}

/// The load is more than the springs can hold anywhere on the drawing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeyondSprings {
    /// The load, kg.
    pub load_kg: f64,
    /// The springs' limit the model holds, N.
    pub max_tension_n: f64,
    /// Points of the drawing solved.
    pub checked: usize,
    /// The smallest largest-tension among them, N (what the easiest point would need).
    pub least_tension_n: f64,
}

/// The result of [`Reach::solve`]: the solution to use and, when the target was out of reach,
/// the stand-in's XY.
#[derive(Debug, Clone, Copy)]
pub struct Reached {
    /// The solution the loop drives to.
    pub solution: IkSolution,
    /// `Some(xy)` when the target was out of reach and `xy` (m) is tracked instead.
    pub stand_in_m: Option<[f64; 2]>,
}

/// Keeps the targets within the loaded robot's reach ([module](self)).
#[derive(Debug, Clone, Default)]
pub struct Reach {
    rest: Option<(f64, [f64; 2])>,
    checked_kg: Option<f64>,
    open: Option<UnreachableSegment>,
    segments: Vec<UnreachableSegment>,
    /// The IK's warm start after the last target in reach.
    last_in_reach: Option<Guess>,
}

fn ik_input(target_m: [f64; 2], load_kg: f64, gravity: Gravity, pretension_n: f64) -> IkInput {
    IkInput {
        target: Target::Xy(target_m),
        load_kg,
        gravity,
        pretension_n,
    }
}

fn largest(t: [f64; 3]) -> f64 {
    t.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

impl Reach {
    /// Nothing checked, nothing out of reach yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The segments so far, the open one included, in time order.
    pub fn segments(&self) -> Vec<UnreachableSegment> {
        let mut all = self.segments.clone();
        all.extend(self.open);
        all
    }

    /// The segments closed after the first `count` (the log writes each once: it passes how
    /// many it has written).
    pub fn closed_since(&self, count: usize) -> &[UnreachableSegment] {
        &self.segments[count.min(self.segments.len())..]
    }

    /// Segments closed so far.
    pub fn closed(&self) -> usize {
        self.segments.len()
    }

    /// The tip XY with every tendon at the pretension and `load_kg` on it, m (cached per load).
    fn rest_m(
        &mut self,
        robot: &Robot,
        load_kg: f64,
        gravity: Gravity,
        pretension_n: f64,
    ) -> Result<[f64; 2], Error> {
        if let Some((kg, xy)) = self.rest {
            if kg == load_kg {
                return Ok(xy);
            }
        }
        let fk = robot.forward(
            &FkInput {
                tensions_n: [pretension_n; 3],
                load_kg,
                gravity,
                motion: [TendonMotion::PullIn; 3],
            },
            &mut Guess::default(),
        )?;
        let xy = [fk.tip_position_m[0], fk.tip_position_m[1]];
        self.rest = Some((load_kg, xy));
        Ok(xy)
    }

    /// The drawing check of the springs' limit ([module](self)): `Err(Ok(_))` when none of
    /// the checked points of `xy_m` is in reach at `load_kg`; `Err(Err((xy_m, e)))` when the
    /// solver failed at the point `xy_m`.
    pub fn check_drawing(
        &mut self,
        robot: &Robot,
        xy_m: &[[f64; 2]],
        load_kg: f64,
        gravity: Gravity,
        pretension_n: f64,
    ) -> Result<(), Result<BeyondSprings, ([f64; 2], Error)>> {
        if self
            .checked_kg
            .is_some_and(|kg| (kg - load_kg).abs() < LOAD_CHECK_KG)
            || xy_m.is_empty()
        {
            return Ok(());
        }
        self.checked_kg = Some(load_kg);
        let every = xy_m.len().div_ceil(CHECK_POINTS).max(1);
        let mut guess = Guess::default();
        let mut least = f64::INFINITY;
        let mut checked = 0;
        for p in xy_m.iter().step_by(every) {
            let input = ik_input(*p, load_kg, gravity, pretension_n);
            let failed = |e| Err((*p, e));
            let mut s = robot.inverse(&input, &mut guess).map_err(failed)?;
            if !s.reachable && !s.tension_limited {
                // Stalled short of the point from the last one's answer: once more, cold.
                guess = Guess::default();
                s = robot.inverse(&input, &mut guess).map_err(failed)?;
            }
            checked += 1;
            if s.reachable {
                return Ok(());
            }
            least = least.min(largest(s.tensions_n));
        }
        Err(Ok(BeyondSprings {
            load_kg,
            max_tension_n: robot.max_tension_n,
            checked,
            least_tension_n: least,
        }))
    }

    /// `first`, the solution for `target_m` from `guess`, if it is in reach; else the stand-in
    /// on the line from the rest pose ([module](self)), with `guess` left at its solution.
    /// `time_s` and `load_kg` go into the segment.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        robot: &Robot,
        first: IkSolution,
        guess: &mut Guess,
        target_m: [f64; 2],
        load_kg: f64,
        gravity: Gravity,
        pretension_n: f64,
        time_s: f64,
    ) -> Result<Reached, Error> {
        if first.reachable {
            self.last_in_reach = Some(*guess);
            if let Some(open) = self.open.take() {
                self.segments.push(open);
            }
            return Ok(Reached {
                solution: first,
                stand_in_m: None,
            });
        }
        let rest = self.rest_m(robot, load_kg, gravity, pretension_n)?;
        let along = |s: f64| {
            [
                rest[0] + s * (target_m[0] - rest[0]),
                rest[1] + s * (target_m[1] - rest[1]),
            ]
        };
        let (mut lo, mut hi) = (0.0, 1.0);
        let mut best: Option<(IkSolution, Guess, [f64; 2])> = None;
        // From the last cycle in reach: the guess the target out of reach left may be far from
        // any solution, and a solve that stalls short of its target says "out of reach" too.
        let mut trial = self.last_in_reach.unwrap_or_default();
        for _ in 0..BISECTION_STEPS {
            let s = 0.5 * (lo + hi);
            let xy = along(s);
            let input = ik_input(xy, load_kg, gravity, pretension_n);
            let mut sol = robot.inverse(&input, &mut trial)?;
            if !sol.reachable && !sol.tension_limited {
                trial = Guess::default();
                sol = robot.inverse(&input, &mut trial)?;
            }
            if sol.reachable {
                lo = s;
                best = Some((sol, trial, xy));
            } else {
                hi = s;
                if let Some((_, g, _)) = best {
                    trial = g;
                }
            }
        }
        let (solution, kept, xy) = match best {
            Some(b) => b,
            None => {
                // Not even 2⁻¹⁰ of the way: the rest pose itself (in range unless the
                // pretension is above the limit, which the solution then says).
                let mut g = *guess;
                let sol = robot.inverse(&ik_input(rest, load_kg, gravity, pretension_n), &mut g)?;
                (sol, g, rest)
            }
        };
        *guess = kept;
        let shortfall_m = (target_m[0] - xy[0]).hypot(target_m[1] - xy[1]);
        let seg = self.open.get_or_insert(UnreachableSegment {
            start_s: time_s,
            end_s: time_s,
            cycles: 0,
            load_kg,
            reference_m: target_m,
            tracked_m: xy,
            shortfall_m,
            tension_limited: false,
        });
        seg.end_s = time_s;
        seg.cycles += 1;
        seg.load_kg = seg.load_kg.max(load_kg);
        seg.tension_limited |= first.tension_limited;
        if shortfall_m > seg.shortfall_m {
            seg.shortfall_m = shortfall_m;
            seg.reference_m = target_m;
            seg.tracked_m = xy;
        }
        Ok(Reached {
            solution,
            stand_in_m: Some(xy),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solve(robot: &Robot, xy: [f64; 2], load_kg: f64, guess: &mut Guess) -> IkSolution {
        robot
            .inverse(&ik_input(xy, load_kg, Gravity::HANGING, 0.0), guess)
            .unwrap()
    }

    #[test]
    fn a_point_out_of_reach_is_tracked_at_the_edge_of_the_loaded_workspace_on_its_line() {
        let robot = Robot::paper();
        let target = [0.030, -0.010];
        let load_kg = 0.2;
        let mut guess = Guess::default();
        let first = solve(&robot, target, load_kg, &mut guess);
        assert!(
            first.tension_limited,
            "30, -10 mm at 200 g should need > 7 N"
        );
        let mut reach = Reach::new();
        let got = reach
            .solve(
                &robot,
                first,
                &mut guess,
                target,
                load_kg,
                Gravity::HANGING,
                0.0,
                1.5,
            )
            .unwrap();
        let xy = got.stand_in_m.expect("a stand-in");
        assert!(got.solution.reachable);
        // On the line from the rest pose (the origin, for the hanging robot) to the target.
        let cross = xy[0] * target[1] - xy[1] * target[0];
        assert!(cross.abs() < 1e-9, "off the line by {cross}");
        // At the edge: the largest tension within 2 % of the limit, and a point 1 % farther
        // out of reach.
        let top = largest(got.solution.tensions_n);
        assert!(
            top <= robot.max_tension_n && top > 0.98 * robot.max_tension_n,
            "{top}"
        );
        let mut g = guess;
        let past = solve(&robot, [xy[0] * 1.01, xy[1] * 1.01], load_kg, &mut g);
        assert!(!past.reachable);
        let seg = reach.segments()[0];
        assert_eq!((seg.start_s, seg.cycles), (1.5, 1));
        let expected = (target[0] - xy[0]).hypot(target[1] - xy[1]);
        assert!((seg.shortfall_m - expected).abs() < 1e-12);
        // A point in reach closes the segment and is solved as it is.
        let near = solve(&robot, [0.005, 0.0], load_kg, &mut guess);
        let got = reach
            .solve(
                &robot,
                near,
                &mut guess,
                [0.005, 0.0],
                load_kg,
                Gravity::HANGING,
                0.0,
                1.6,
            )
            .unwrap();
        assert!(got.stand_in_m.is_none());
        assert_eq!(reach.closed(), 1);
    }

    #[test]
    fn the_drawing_check_stops_only_when_no_point_is_in_reach() {
        let robot = Robot::paper();
        let ring: Vec<[f64; 2]> = (0..40)
            .map(|k| {
                let a = k as f64 * core::f64::consts::TAU / 40.0;
                [0.025 * a.cos(), 0.025 * a.sin()]
            })
            .collect();
        let mut reach = Reach::new();
        assert!(
            reach
                .check_drawing(&robot, &ring, 0.02, Gravity::HANGING, 0.0)
                .is_ok()
        );
        let err = reach
            .check_drawing(&robot, &ring, 0.45, Gravity::HANGING, 0.0)
            .expect_err("450 g on a 25 mm ring");
        let beyond = err.expect("a limit, not a solver error");
        assert_eq!(beyond.checked, 40);
        assert!(beyond.least_tension_n > robot.max_tension_n);
        // Within 1 g of the last check nothing is solved again.
        assert!(
            reach
                .check_drawing(&robot, &ring, 0.4505, Gravity::HANGING, 0.0)
                .is_ok()
        );
    }
}
