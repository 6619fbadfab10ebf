//! The fan (issue #24): absent by default, when present it cools the springs it blows on
//! several times faster and leaves the others alone.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use smarod_hal::{ErrorKind, Hardware, HardwareError};
use smarod_sim_plant::config::{Fan, RodModel, TrueRobot};
use smarod_sim_plant::{PlantConfig, SimPlant};

fn plant(fan: Fan) -> SimPlant {
    let config = PlantConfig {
        robot: TrueRobot {
            model: RodModel::ConstantCurvature,
            ..TrueRobot::default()
        },
        fan,
        ..PlantConfig::default()
    };
    SimPlant::new(config, 3).unwrap()
}

/// Heats springs 1 and 2 for 60 s, switches them off with the fan at `fan_duty` and returns
/// how far each spring's temperature fell in the next 5 s, K, and spring 1's tension fall, N.
fn fall_in_5_s(p: &mut SimPlant, fan_duty: f64) -> ([f64; 3], f64) {
    p.set_duties([0.6, 0.6, 0.0]).unwrap();
    p.wait_until(60.0).unwrap();
    let hot = p.state();
    let hot_n = p.read().unwrap().tensions_n[0];
    p.set_duties([0.0; 3]).unwrap();
    if p.has_fan() {
        p.set_fan(fan_duty).unwrap();
    }
    p.wait_until(65.0).unwrap();
    let later = p.state();
    let later_n = p.read().unwrap().tensions_n[0];
    (
        [0, 1, 2].map(|i| hot.temperatures_c[i] - later.temperatures_c[i]),
        hot_n - later_n,
    )
}

#[test]
fn the_fan_cools_the_springs_it_blows_on_faster_and_no_others() {
    let still = fall_in_5_s(&mut plant(Fan::default()), 0.0);
    let fan = Fan {
        present: true,
        springs: vec![1],
        ..Fan::default()
    };
    let mut p = plant(fan.clone());
    assert!(p.has_fan());
    let blown = fall_in_5_s(&mut p, 1.0);
    // Spring 1 is blown on: it cools much further in the same 5 s, and its tension falls
    // further; spring 2 is not blown on and cools as in still air (within 0.5 K: its latent
    // heat follows its stress, which spring 1's relaxing changes through the rod).
    assert!(
        blown.0[0] > 2.0 * still.0[0] && still.0[0] > 1.0,
        "{blown:?} vs {still:?}"
    );
    assert!(blown.1 > 1.5 * still.1, "{blown:?} vs {still:?}");
    assert!(
        (blown.0[1] - still.0[1]).abs() < 0.5,
        "{blown:?} vs {still:?}"
    );
    // A fan that stays off changes nothing.
    let off = fall_in_5_s(&mut plant(fan), 0.0);
    assert_eq!(off.0, still.0);
}

#[test]
fn a_fan_duty_out_of_range_or_for_a_plant_without_a_fan_is_refused() {
    let mut none = plant(Fan::default());
    assert!(!none.has_fan());
    let e = none.set_fan(0.5).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::OutOfRange);
    assert!(e.to_string().contains("without a fan"), "{e}");
    none.set_fan(0.0).unwrap();
    let mut with = plant(Fan {
        present: true,
        ..Fan::default()
    });
    for bad in [-0.1, 1.5, f64::NAN] {
        let e = with.set_fan(bad).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::OutOfRange, "{bad}");
    }
    with.set_fan(1.0).unwrap();
    with.outputs_off().unwrap();
}
