//! The gap between the plant's rod and another model, case by case: the plant's disk rod is
//! brought to each case from the straight rod by pulling in (tensions and load ramped from
//! zero, friction committed on the way, as on the robot), and its tip compared with the tip
//! the other model gives for the same load-cell tensions and load.

use crate::config::TrueRobot;
use crate::disks::{DiskRod, DiskRodError};

/// One load case of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Case {
    /// Short label.
    pub name: &'static str,
    /// Load-cell tensions, N.
    pub tensions_n: [f64; 3],
    /// Carried load, kg.
    pub load_kg: f64,
}

/// The cases of `smarod plant-compare`: one tendon at 0–4 N, two tendons, 0–30 g.
pub fn standard_cases() -> Vec<Case> {
    let mut cases = Vec::new();
    for (name, t) in [
        ("one tendon 0 N", 0.0),
        ("one tendon 1 N", 1.0),
        ("one tendon 2 N", 2.0),
        ("one tendon 3 N", 3.0),
        ("one tendon 4 N", 4.0),
    ] {
        cases.push(Case {
            name,
            tensions_n: [t, 0.0, 0.0],
            load_kg: 0.0,
        });
    }
    cases.push(Case {
        name: "two tendons 2 + 2 N",
        tensions_n: [2.0, 2.0, 0.0],
        load_kg: 0.0,
    });
    cases.push(Case {
        name: "two tendons 3 + 1 N",
        tensions_n: [3.0, 1.0, 0.0],
        load_kg: 0.0,
    });
    for (name, g) in [
        ("2 N with 10 g", 10.0),
        ("2 N with 20 g", 20.0),
        ("2 N with 30 g", 30.0),
    ] {
        cases.push(Case {
            name,
            tensions_n: [2.0, 0.0, 0.0],
            load_kg: g * 1e-3,
        });
    }
    cases
}

/// Steps of the ramp that brings the plant's rod to a case.
pub const RAMP_STEPS: u32 = 20;

/// The plant rod's tip for `case`, reached by pulling in from the straight rod.
pub fn plant_tip_m(robot: &TrueRobot, case: &Case) -> Result<[f64; 3], DiskRodError> {
    let mut rod = DiskRod::new(robot.disk_params());
    let slack = robot.tendons_slack;
    let mut tip = [0.0; 3];
    for k in 1..=RAMP_STEPS {
        let a = f64::from(k) / f64::from(RAMP_STEPS);
        let t = if slack {
            [0.0; 3]
        } else {
            case.tensions_n.map(|t| t * a)
        };
        tip = rod.solve(t, case.load_kg * a)?.tip_m;
        rod.commit();
    }
    Ok(tip)
}
