//! `smarod ik`: the tensions that put the tip at a target.

use super::common::{ModelArgs, mm, model_error, num, nums, print_json, say};
use crate::args::parse_point;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_cosserat::{Guess, IkInput, Target};

/// The smallest non-zero target coordinate, mm (a picometre).
const MIN_COORDINATE_MM: f64 = 1e-9;

/// Inverse kinematics: tendon tensions for a target tip position.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Target tip position in mm: X,Y (z on the reachable surface) or X,Y,Z (answered with
    /// the nearest reachable point).
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    pub target_mm: crate::args::Point,
    /// Tension added to all three tendons, N.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub pretension_n: f64,
    #[command(flatten)]
    pub model: ModelArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `smarod ik`.
pub fn run(args: Args) -> CliResult {
    let robot = args.model.robot()?;
    if !args.pretension_n.is_finite() || args.pretension_n < 0.0 {
        return Err(CliError::BadInput(format!(
            "--pretension-n {} is out of range: must be finite and >= 0 N",
            num(args.pretension_n)
        )));
    }
    let t = &args.target_mm.0;
    let target_text = nums(t);
    if t.iter().any(|v| !v.is_finite()) {
        return Err(CliError::BadInput(format!(
            "--target-mm {target_text}: every coordinate must be a finite number"
        )));
    }
    // No tip gets farther from the base than the rod is long: a target beyond twice that is
    // refused before the solver (whose steps would overflow on 1e308).
    let length_mm = robot.rod.length_m * 1e3;
    let far_mm = t.iter().fold(0.0_f64, |a, &v| a.hypot(v));
    if far_mm > 2.0 * length_mm {
        return Err(CliError::BadInput(format!(
            "target {target_text} mm is unreachable: it is {} mm from the base, and no tip of a {length_mm} mm rod gets farther than {length_mm} mm",
            num(far_mm)
        )));
    }
    // A coordinate that is not 0 but below a picometre is refused rather than read as 0
    // (silently rounding a target is not ours to do): it is far below any tip sensor, and its
    // square underflows in the solver (1e-300 mm gave NaN).
    if let Some(&tiny) = t.iter().find(|v| **v != 0.0 && v.abs() < MIN_COORDINATE_MM) {
        return Err(CliError::BadInput(format!(
            "--target-mm {target_text}: coordinate {} mm is below the {} mm resolution of a target (write 0 for the rod's axis)",
            num(tiny),
            num(MIN_COORDINATE_MM)
        )));
    }
    let m: Vec<f64> = t.iter().map(|&v| v * 1e-3).collect();
    let target = match m.len() {
        2 => Target::Xy([m[0], m[1]]),
        _ => Target::Xyz([m[0], m[1], m[2]]),
    };
    let input = IkInput {
        target,
        load_kg: args.model.load_kg()?,
        gravity: args.model.gravity()?,
        pretension_n: args.pretension_n,
    };
    let sol = robot
        .inverse(&input, &mut Guess::default())
        .map_err(model_error)?;
    let tip = mm(sol.tip_position_m);
    if args.json {
        print_json(&json!({
            "target_mm": t,
            "tensions_n": sol.tensions_n,
            "moment_nm": sol.moment_nm,
            "tip_mm": tip,
            "reachable": sol.reachable,
            "tension_limited": sol.tension_limited,
            "distance_mm": sol.distance_m * 1e3,
            "bend_angle_deg": sol.bend_angle_rad.to_degrees(),
            "iterations": sol.iterations,
            "residual": sol.residual,
        }))?;
    } else {
        say!(
            "tensions      {:>9.4} {:>9.4} {:>9.4}  N",
            sol.tensions_n[0],
            sol.tensions_n[1],
            sol.tensions_n[2]
        );
        say!(
            "moment        {:>9.6} {:>9.6}  N·m (section frame Mx, My)",
            sol.moment_nm[0],
            sol.moment_nm[1]
        );
        say!(
            "tip           {:>9.4} {:>9.4} {:>9.4}  mm",
            tip[0],
            tip[1],
            tip[2]
        );
        say!("reachable     {}", sol.reachable);
        say!("distance      {:>9.4}  mm", sol.distance_m * 1e3);
        say!(
            "bend angle    {:>9.3}  deg",
            sol.bend_angle_rad.to_degrees()
        );
        say!(
            "solver        {} iterations, residual {:.1e}",
            sol.iterations,
            sol.residual
        );
    }
    if sol.tension_limited {
        let (i, f) = sol
            .tensions_n
            .iter()
            .enumerate()
            .fold((0, 0.0), |a, (i, &f)| if f > a.1 { (i, f) } else { a });
        return Err(CliError::BadInput(format!(
            "target {target_text} mm needs {f:.3} N on tendon {}, above the spring limit of {} N",
            i + 1,
            robot.max_tension_n
        )));
    }
    if !sol.reachable {
        return Err(CliError::BadInput(format!(
            "target {target_text} mm is unreachable: the nearest reachable tip ({:.3}, {:.3}, {:.3}) mm is {:.3} mm away (tolerance {} mm)",
            tip[0],
            tip[1],
            tip[2],
            sol.distance_m * 1e3,
            smarod_cosserat::REACH_TOLERANCE_M * 1e3
        )));
    }
    Ok(())
}
