//! The host-side error type.

use smarod_hal::{ErrorKind, HardwareError};

use crate::message::NackCode;

/// What went wrong talking to the Arduino.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ArduinoError {
    /// The serial port could not be opened.
    #[error("cannot open serial port {path}: {source}")]
    Open {
        /// The port.
        path: String,
        /// Why.
        source: serialport::Error,
    },
    /// Reading or writing the port failed (unplugged, closed).
    #[error("serial port {path}: {source}")]
    Io {
        /// The port.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// No answer in time.
    #[error("no {what} from the firmware within {timeout_ms} ms")]
    Timeout {
        /// What was awaited.
        what: &'static str,
        /// How long.
        timeout_ms: u64,
    },
    /// The firmware refused a request.
    #[error("firmware refused message type 0x{msg_type:02x}: {code}")]
    Nack {
        /// The refused message type.
        msg_type: u8,
        /// The firmware's reason.
        code: NackCode,
    },
    /// A value outside its allowed range, refused before it was sent.
    #[error("{what} = {value} is outside {limit}")]
    OutOfRange {
        /// The quantity.
        what: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range.
        limit: &'static str,
    },
    /// The firmware speaks another protocol version.
    #[error("firmware speaks protocol version {found}, this host speaks {expected}")]
    ProtocolVersion {
        /// The firmware's version.
        found: u8,
        /// Ours.
        expected: u8,
    },
    /// The firmware answered with a message that does not fit the request.
    #[error("unexpected answer (message type 0x{msg_type:02x}) to message type 0x{request:02x}")]
    Unexpected {
        /// The request's type.
        request: u8,
        /// The answer's type.
        msg_type: u8,
    },
}

impl HardwareError for ArduinoError {
    fn kind(&self) -> ErrorKind {
        match self {
            ArduinoError::Open { .. } | ArduinoError::Io { .. } => ErrorKind::LinkLost,
            ArduinoError::Timeout { .. } => ErrorKind::Timeout,
            ArduinoError::OutOfRange { .. } => ErrorKind::OutOfRange,
            ArduinoError::Nack {
                code: NackCode::OutOfRange,
                ..
            } => ErrorKind::OutOfRange,
            ArduinoError::Nack {
                code: NackCode::SensorFault,
                ..
            } => ErrorKind::SensorFault,
            _ => ErrorKind::Other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_map_to_the_kinds_the_control_loop_acts_on() {
        let timeout = ArduinoError::Timeout {
            what: "answer",
            timeout_ms: 300,
        };
        assert_eq!(timeout.kind(), ErrorKind::Timeout);
        let io = ArduinoError::Io {
            path: "/dev/ttyACM0".into(),
            source: std::io::Error::new(std::io::ErrorKind::BrokenPipe, "gone"),
        };
        assert_eq!(io.kind(), ErrorKind::LinkLost);
        let range = ArduinoError::OutOfRange {
            what: "duty",
            value: 1.5,
            limit: "[0, 1]",
        };
        assert_eq!(range.kind(), ErrorKind::OutOfRange);
        assert_eq!(range.to_string(), "duty = 1.5 is outside [0, 1]");
        let nack = ArduinoError::Nack {
            msg_type: 4,
            code: NackCode::SensorFault,
        };
        assert_eq!(nack.kind(), ErrorKind::SensorFault);
        let busy = ArduinoError::Nack {
            msg_type: 5,
            code: NackCode::Busy,
        };
        assert_eq!(busy.kind(), ErrorKind::Other);
    }
}
