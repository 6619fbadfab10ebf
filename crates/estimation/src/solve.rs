//! Forward kinematics that survives hard cold starts.
//!
//! The shooting solver's Newton loop starts from the straight rod; with a large hanging load
//! and a large bend (100 g and 2.3 N, say) it can miss the solution from a cold start even
//! though the solution exists and is found from a neighbour. [`forward_robust`] first tries the
//! caller's warm start, then walks the load up from zero in steps (continuation), each step
//! warm-started from the last.

use smarod_cosserat::{Error, FkInput, FkSolution, Guess, Robot};

/// [`Robot::forward`] with a load-continuation fallback. `guess` is updated on success.
pub fn forward_robust(
    robot: &Robot,
    input: &FkInput,
    guess: &mut Guess,
) -> Result<FkSolution, Error> {
    let mut g = *guess;
    let first = match robot.forward(input, &mut g) {
        Ok(fk) => {
            *guess = g;
            return Ok(fk);
        }
        Err(e @ (Error::NotConverged { .. } | Error::SingularJacobian)) => e,
        Err(e) => return Err(e),
    };
    for steps in [4usize, 16] {
        let mut g = Guess::default();
        let mut last = Err(first);
        for k in 0..=steps {
            let f = k as f64 / steps as f64;
            let step = FkInput {
                load_kg: input.load_kg * f,
                tensions_n: input.tensions_n.map(|t| t * (0.5 + 0.5 * f)),
                ..*input
            };
            last = robot.forward(&step, &mut g);
            if last.is_err() {
                break;
            }
        }
        if let Ok(fk) = last {
            *guess = g;
            return Ok(fk);
        }
    }
    Err(first)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn continuation_solves_a_heavy_load_the_cold_start_misses() {
        let robot = Robot::paper();
        let input = FkInput {
            load_kg: 0.1,
            ..FkInput::new([2.26, 0.1, 0.1])
        };
        let mut g = Guess::default();
        let fk = forward_robust(&robot, &input, &mut g).unwrap();
        assert!(fk.residual < 1e-8);
        // The answer is the solver's own (a warm solve from it reproduces it).
        let again = robot.forward(&input, &mut g).unwrap();
        assert!((again.tip_position_m[0] - fk.tip_position_m[0]).abs() < 1e-9);
    }
}
