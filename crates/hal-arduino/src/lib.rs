//! The serial link to smarod's Arduino: the framed protocol of `docs/protocol.md` and
//! [`ArduinoRobot`], which puts the real robot behind `smarod_hal::Hardware`.
//!
//! The codec ([`cobs`], [`frame`], [`message`]) is `no_std` and allocation-free (build with
//! `default-features = false`); the byte-exact vectors in `docs/protocol-vectors.json` are
//! shared with the firmware's host tests. Frames are COBS(payload ‖ CRC-16/CCITT-FALSE, LE)
//! followed by a 0x00 delimiter.
//!
//! ```
//! use smarod_hal_arduino::frame::{self, FeedResult, FrameAccumulator, MAX_PAYLOAD, MAX_WIRE};
//! use smarod_hal_arduino::message::{Request, Response};
//!
//! let mut payload = [0u8; MAX_PAYLOAD];
//! let n = Request::SetDuties([2500, 0, 0]).encode(7, &mut payload);
//! let mut wire = [0u8; MAX_WIRE];
//! let w = frame::encode(&payload[..n], &mut wire).unwrap();
//! assert_eq!(wire[w - 1], 0); // the delimiter
//!
//! let mut acc = FrameAccumulator::<64>::new();
//! match acc.feed(&wire[..w]) {
//!     FeedResult::Success { payload, .. } => {
//!         assert_eq!(Request::decode(payload), Ok((7, Request::SetDuties([2500, 0, 0]))));
//!     }
//!     other => panic!("{other:?}"),
//! }
//! # let _ = Response::Ack { ref_type: 2 };
//! ```
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

pub mod cobs;
pub mod frame;
pub mod message;

#[cfg(feature = "std")]
mod error;
#[cfg(feature = "std")]
mod robot;

#[cfg(feature = "std")]
pub use error::ArduinoError;
#[cfg(feature = "std")]
pub use robot::{ArduinoConfig, ArduinoRobot, Counters};

/// Serial ports on this machine (paths), for `smarod ports`.
#[cfg(feature = "std")]
pub fn list_ports() -> Result<Vec<String>, ArduinoError> {
    serialport::available_ports()
        .map(|ports| ports.into_iter().map(|p| p.port_name).collect())
        .map_err(|source| ArduinoError::Open {
            path: String::from("(port enumeration)"),
            source,
        })
}
