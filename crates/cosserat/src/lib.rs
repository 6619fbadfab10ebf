//! Cosserat-rod model of smarod's tendon-driven continuum robot (no_std, no alloc).
//!
//! The backbone is a static, inextensible, unshearable Cosserat rod clamped at the base with
//! +Z along the undeformed backbone. Three tendons at radius L0 pull the tip toward their
//! side; their tensions enter as a section-frame moment (or, optionally, as the paper's tip
//! moment). Gravity and a carried tip mass load the rod. Everything is SI, fixed-size and
//! allocation-free, so the same code runs on the host and on a Cortex-M4F.
//!
//! * [`Robot::forward`]: load-cell tensions → shape and tip pose (shape sensing).
//! * [`Robot::inverse`]: target tip position → tensions (with the nearest reachable point
//!   when the target is off the workspace).
//! * [`allocate`]: section moment → non-negative tensions (two tendons at most).
//!
//! ```
//! use smarod_cosserat::{FkInput, Guess, IkInput, Robot};
//!
//! let robot = Robot::paper();
//! let mut guess = Guess::default();
//! // Pull tendon 1 (on +X) with 2 N: the tip swings toward +X.
//! let fk = robot.forward(&FkInput::new([2.0, 0.0, 0.0]), &mut guess).unwrap();
//! assert!(fk.tip_position_m[0] > 0.03);
//! // And back: the tensions for that tip position.
//! let [x, y, _] = fk.tip_position_m;
//! let ik = robot.inverse(&IkInput::xy(x, y), &mut guess).unwrap();
//! assert!((ik.tensions_n[0] - 2.0).abs() < 1e-6);
//! ```
#![cfg_attr(not(test), no_std)]
#![warn(missing_docs)]

mod allocate;
mod error;
mod forward;
mod guess;
mod inverse;
mod newton;
mod params;
mod rod;

pub use allocate::allocate;
pub use error::Error;
pub use forward::{FkInput, FkSolution};
pub use guess::Guess;
pub use inverse::{IkInput, IkSolution, REACH_TOLERANCE_M, Target};
pub use params::{
    Friction, Gravity, MAX_FRICTION_MU, MAX_LOAD_KG, MAX_TENSION_N, Robot, RodParams,
    STANDARD_GRAVITY_M_PER_S2, SolverOptions, TendonModel, TendonMotion, Tendons,
};
pub use rod::{BACKBONE_POINTS, STEPS};
