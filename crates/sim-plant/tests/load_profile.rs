//! The plant's carried load follows its profile, from the start the job gives it.

use smarod_hal::Hardware;
use smarod_sim_plant::{PlantConfig, PlantError, SimPlant};

fn plant_with(profile: &str) -> Result<SimPlant, PlantError> {
    let mut config = PlantConfig::default();
    config.robot.load_profile = Some(profile.into());
    SimPlant::new(config, 1)
}

#[test]
fn carried_load_follows_the_config_profile_from_plant_time_zero() {
    let mut plant = plant_with("0:0,2:10,4:10,4:0").unwrap();
    plant.wait_until(1.0).unwrap();
    assert!((plant.state().load_kg - 0.005).abs() < 1e-9);
    plant.wait_until(3.0).unwrap();
    assert!((plant.state().load_kg - 0.010).abs() < 1e-9);
    plant.wait_until(4.5).unwrap();
    assert_eq!(plant.state().load_kg, 0.0);
}

#[test]
fn an_unset_origin_holds_the_first_value_until_the_job_sets_it() {
    let mut plant = plant_with("0:20,1:0").unwrap();
    let origin = plant.load_profile_origin();
    origin.set_s(f64::INFINITY);
    plant.wait_until(5.0).unwrap();
    assert!((plant.state().load_kg - 0.020).abs() < 1e-9);
    origin.set_s(5.0);
    plant.wait_until(5.5).unwrap();
    assert!((plant.state().load_kg - 0.010).abs() < 1e-9);
}

#[test]
fn a_bad_config_profile_is_refused_by_key_value_and_limit() {
    for (text, want) in [
        (
            "0:0,10:-3",
            "'10:-3': -3 g is out of range: must be within 0..=500 g",
        ),
        (
            "0:0,10:501",
            "501 g is out of range: must be within 0..=500 g",
        ),
        ("10:0,5:1", "time 5 s comes after 10 s"),
    ] {
        let e = plant_with(text).unwrap_err().to_string();
        assert!(e.contains("robot.load_profile") && e.contains(want), "{e}");
    }
}
