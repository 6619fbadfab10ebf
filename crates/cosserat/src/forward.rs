//! Forward kinematics (shape sensing): load-cell tensions → backbone shape and tip pose.

use crate::guess::{Guess, check_finite3, continuation};
use crate::newton::{BaseMomentGuess, solve_base_moment};
use crate::rod::{BACKBONE_POINTS, Shot, ShotEnd};
use crate::{Error, Gravity, Robot, TendonMotion};

/// One forward-kinematics load case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FkInput {
    /// Load-cell tensions of tendons 1, 2, 3.
    pub tensions_n: [f64; 3],
    /// Carried mass at the tip (the robot's own tip-mass offset is added to it).
    pub load_kg: f64,
    /// Gravity in the base frame.
    pub gravity: Gravity,
    /// Whether each tendon is being pulled in or paying out (matters with friction).
    pub motion: [TendonMotion; 3],
}

impl FkInput {
    /// Tensions with no load, the hanging robot and every tendon pulling in.
    pub fn new(tensions_n: [f64; 3]) -> Self {
        FkInput {
            tensions_n,
            load_kg: 0.0,
            gravity: Gravity::HANGING,
            motion: [TendonMotion::PullIn; 3],
        }
    }
}

/// The solved shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FkSolution {
    /// Tip position p(L) in the base frame.
    pub tip_position_m: [f64; 3],
    /// Tip orientation R(L), row-major.
    pub tip_rotation: [[f64; 3]; 3],
    /// Backbone positions from base (index 0) to tip, equally spaced in arc length.
    pub backbone_m: [[f64; 3]; BACKBONE_POINTS],
    /// Path length of each tendon inside the robot (what the spring stretch follows).
    pub tendon_lengths_m: [f64; 3],
    /// Angle between the base and tip tangents.
    pub bend_angle_rad: f64,
    /// Internal moment at the base, m(0), base frame.
    pub base_moment_nm: [f64; 3],
    /// Tensions that reach the tip after friction.
    pub effective_tensions_n: [f64; 3],
    /// Final dimensionless residual.
    pub residual: f64,
    /// Newton iterations spent.
    pub iterations: u32,
}

impl Robot {
    /// Checks load-cell tensions against 0 ≤ F ≤ `max_tension_n`.
    pub fn check_tensions(&self, tensions_n: [f64; 3]) -> Result<(), Error> {
        check_finite3(&tensions_n, "tension")?;
        for (index, &t) in tensions_n.iter().enumerate() {
            if !(0.0..=self.max_tension_n).contains(&t) {
                return Err(Error::TensionOutOfRange {
                    index,
                    tension_n: t,
                    max_n: self.max_tension_n,
                });
            }
        }
        Ok(())
    }

    /// Forward kinematics: the shape for measured load-cell tensions.
    ///
    /// With capstan friction the bend angle φ (known only after a shot) is solved together
    /// with the base moment by a secant iteration on φ around the Newton loop.
    ///
    /// When Newton cannot reach the answer from the guess (a heavy load far from the straight
    /// rod, from a cold start), the load case is approached by continuation: tensions and loads
    /// scaled from zero in steps, each solve warm-started from the last, with more steps when a
    /// step fails. The solver's error is returned only if that fails too.
    pub fn forward(&self, input: &FkInput, guess: &mut Guess) -> Result<FkSolution, Error> {
        self.validate()?;
        self.check_tensions(input.tensions_n)?;
        self.check_load(input.load_kg)?;
        let first = match self.forward_from(input, guess) {
            Ok(sol) => return Ok(sol),
            Err(e @ (Error::NotConverged { .. } | Error::SingularJacobian)) => e,
            Err(e) => return Err(e),
        };
        continuation(first, 1, guess, |f, g| {
            let scaled = FkInput {
                tensions_n: input.tensions_n.map(|t| t * f),
                load_kg: input.load_kg * f,
                ..*input
            };
            self.forward_from(&scaled, g)
        })
    }

    /// One solve from `guess`, without continuation.
    fn forward_from(&self, input: &FkInput, guess: &mut Guess) -> Result<FkSolution, Error> {
        let mut shot = Shot::new(
            self,
            input.load_kg + self.tip_mass_offset_kg,
            input.gravity.vector_m_per_s2(),
        );
        let tol = self.solver.tolerance;
        let max_it = self.solver.max_iterations;
        let mut backbone = [[0.0; 3]; BACKBONE_POINTS];
        if shot.distributed {
            // The tension profile follows ψ(s) inside the shot: one Newton solve, no outer
            // iteration on the angle.
            let split = |motion: TendonMotion| -> [f64; 3] {
                let t: [f64; 3] = core::array::from_fn(|i| {
                    if input.motion[i] == motion {
                        input.tensions_n[i]
                    } else {
                        0.0
                    }
                });
                let m = self.tendons.moment_nm(t);
                [m[0], m[1], 0.0]
            };
            shot.pay_out_mt = split(TendonMotion::PayOut);
            let s = solve_base_moment(
                &shot,
                split(TendonMotion::PullIn),
                &mut guess.base,
                tol,
                max_it,
                &mut backbone,
            )?;
            let psi = s.end.friction_angle_rad;
            let mut tensions = input.tensions_n;
            for (ti, m) in tensions.iter_mut().zip(input.motion) {
                *ti *= self.friction.factor(m, psi);
            }
            guess.bend_angle_rad = s.end.bend_angle_rad();
            return Ok(self.fk_solution(
                &shot,
                &s.end,
                &guess.base,
                backbone,
                tensions,
                s.residual,
                s.iterations,
            ));
        }
        let effective = |phi: f64| -> [f64; 3] {
            let mut t = input.tensions_n;
            for (ti, m) in t.iter_mut().zip(input.motion) {
                *ti *= self.friction.factor(m, phi);
            }
            t
        };
        let moment = |t: [f64; 3]| -> [f64; 3] {
            let m = self.tendons.moment_nm(t);
            [m[0], m[1], 0.0]
        };

        let mut iterations = 0;
        let mut phi = if guess.bend_angle_rad.is_finite() {
            guess.bend_angle_rad
        } else {
            0.0
        };
        let mut solve = |phi: f64, backbone: &mut [[f64; 3]; BACKBONE_POINTS], it: &mut u32| {
            let t = effective(phi);
            let s = solve_base_moment(&shot, moment(t), &mut guess.base, tol, max_it, backbone)?;
            *it += s.iterations;
            Ok::<_, Error>((s, t))
        };
        let (mut solved, mut tensions) = solve(phi, &mut backbone, &mut iterations)?;
        let mut residual = solved.residual;
        if self.friction.mu() > 0.0 {
            // g(φ) = φ(shape(φ)) − φ; fixed-point first, then secant steps.
            let mut g = solved.end.bend_angle_rad() - phi;
            let mut prev: Option<(f64, f64)> = None;
            let mut outer = 0;
            while g.abs() > tol {
                outer += 1;
                if outer > max_it {
                    return Err(Error::NotConverged {
                        residual: g.abs(),
                        iterations,
                    });
                }
                let next = match prev {
                    Some((p0, g0)) if (g - g0).abs() > 1e-300 => phi - g * (phi - p0) / (g - g0),
                    _ => phi + g,
                };
                prev = Some((phi, g));
                phi = next.clamp(0.0, core::f64::consts::PI);
                let (s, t) = solve(phi, &mut backbone, &mut iterations)?;
                solved = s;
                tensions = t;
                g = solved.end.bend_angle_rad() - phi;
            }
            residual = residual.max(solved.residual).max(g.abs());
        }
        guess.bend_angle_rad = solved.end.bend_angle_rad();
        Ok(self.fk_solution(
            &shot,
            &solved.end,
            &guess.base,
            backbone,
            tensions,
            residual,
            iterations,
        ))
    }

    #[allow(clippy::too_many_arguments)]
    pub(crate) fn fk_solution(
        &self,
        shot: &Shot,
        end: &ShotEnd,
        base: &BaseMomentGuess,
        backbone: [[f64; 3]; BACKBONE_POINTS],
        effective_tensions_n: [f64; 3],
        residual: f64,
        iterations: u32,
    ) -> FkSolution {
        let scale = shot.moment_scale_nm();
        FkSolution {
            tip_position_m: end.position_m,
            tip_rotation: end.rotation,
            backbone_m: backbone,
            tendon_lengths_m: end.tendon_lengths_m,
            bend_angle_rad: end.bend_angle_rad(),
            base_moment_nm: [base.x[0] * scale, base.x[1] * scale, base.x[2] * scale],
            effective_tensions_n,
            residual,
            iterations,
        }
    }
}
