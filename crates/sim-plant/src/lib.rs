//! The simulated smarod robot: three SMA springs, three HX711 load cells and the true
//! Cosserat rod, behind the same [`Hardware`](smarod_hal::Hardware) trait as the real
//! Arduino robot, so every test on the simulator runs the control loop's real code path.
//!
//! The plant is meant to be honest: slow (convective cooling with a 10–20 s time constant),
//! hysteretic (a martensite fraction with stress-shifted transformation temperatures), noisy
//! (24-bit load cells, drafts, PWM quantisation) and never exactly the controller's model (the
//! true rod's modulus, tip mass, friction and load differ). Every number is in one TOML
//! [`PlantConfig`]; a seed makes a run reproducible bit for bit; time is simulated.
//!
//! ```
//! use smarod_hal::Hardware;
//! use smarod_sim_plant::{PlantConfig, SimPlant};
//!
//! let mut plant = SimPlant::new(PlantConfig::default(), 7)?;
//! plant.set_duties([0.4, 0.0, 0.0])?;
//! plant.wait_until(5.0)?;
//! let m = plant.read()?;
//! assert!(m.tensions_n[0] > m.tensions_n[1]);
//! # Ok::<(), smarod_sim_plant::PlantError>(())
//! ```

pub mod compare;
pub mod config;
pub mod disks;
pub mod error;
pub mod experiments;
pub mod load_profile;
pub mod loadcell;
pub mod obstacles;
pub mod plant;
pub mod rng;
pub mod rod;
pub mod sma;

pub use config::{DEFAULT_TOML, FaultKind, FaultSpec, PlantConfig};
pub use error::PlantError;
pub use obstacles::{BodyClearance, Collision, ObstacleShape, PlantObstacle};
pub use plant::{PlantState, SimPlant};

/// Standard gravity, m/s² (the cosserat crate's value).
pub const GRAVITY_M_PER_S2: f64 = 9.81;
