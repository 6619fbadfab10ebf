//! `smarod fk`: shape sensing from three tendon tensions.

use super::common::{ModelArgs, mm, model_error, num, print_json, say};
use crate::args::parse_list;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_cosserat::{FkInput, Guess};

/// Forward kinematics: the robot's shape for measured tendon tensions.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Load-cell tensions of tendons 1, 2, 3 in newtons (0–7 N).
    #[arg(long, value_parser = parse_list::<3>, allow_hyphen_values = true)]
    pub tensions: [f64; 3],
    #[command(flatten)]
    pub model: ModelArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `smarod fk`.
pub fn run(args: Args) -> CliResult {
    let robot = args.model.robot()?;
    for (i, &t) in args.tensions.iter().enumerate() {
        if !(t.is_finite() && (0.0..=robot.max_tension_n).contains(&t)) {
            return Err(CliError::BadInput(format!(
                "--tensions: tension {} N of tendon {} is out of range: must be within 0..={} N",
                num(t),
                i + 1,
                robot.max_tension_n
            )));
        }
    }
    let input = FkInput {
        load_kg: args.model.load_kg()?,
        gravity: args.model.gravity()?,
        ..FkInput::new(args.tensions)
    };
    let sol = robot
        .forward(&input, &mut Guess::default())
        .map_err(model_error)?;
    let tip = mm(sol.tip_position_m);
    let rotation: Vec<f64> = sol.tip_rotation.iter().flatten().copied().collect();
    let backbone: Vec<[f64; 3]> = sol.backbone_m.iter().map(|p| mm(*p)).collect();
    if args.json {
        return print_json(&json!({
            "tensions_n": args.tensions,
            "load_g": args.model.load_g,
            "tip_mm": tip,
            "tip_rotation": rotation,
            "bend_angle_deg": sol.bend_angle_rad.to_degrees(),
            "tendon_lengths_mm": sol.tendon_lengths_m.map(|v| v * 1e3),
            "effective_tensions_n": sol.effective_tensions_n,
            "backbone_mm": backbone,
            "iterations": sol.iterations,
            "residual": sol.residual,
        }));
    }
    say!(
        "tensions      {:>9.4} {:>9.4} {:>9.4}  N",
        args.tensions[0],
        args.tensions[1],
        args.tensions[2]
    );
    say!("load          {:>9.3}  g", args.model.load_g);
    say!(
        "tip           {:>9.4} {:>9.4} {:>9.4}  mm",
        tip[0],
        tip[1],
        tip[2]
    );
    say!(
        "bend angle    {:>9.3}  deg",
        sol.bend_angle_rad.to_degrees()
    );
    say!(
        "tendon paths  {:>9.4} {:>9.4} {:>9.4}  mm",
        sol.tendon_lengths_m[0] * 1e3,
        sol.tendon_lengths_m[1] * 1e3,
        sol.tendon_lengths_m[2] * 1e3
    );
    say!(
        "solver        {} iterations, residual {:.1e}",
        sol.iterations,
        sol.residual
    );
    Ok(())
}
