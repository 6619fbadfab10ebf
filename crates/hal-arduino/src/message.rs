//! The messages of protocol version 1 (docs/protocol.md): header `[version, type, seq]`, then
//! a little-endian body.

use core::fmt;

use crate::frame::MAX_PAYLOAD;

/// The protocol version this crate speaks.
pub const PROTOCOL_VERSION: u8 = 1;
/// Duties travel as parts per 10 000.
pub const DUTY_FULL: u16 = 10_000;

/// Message type bytes.
#[allow(missing_docs)]
pub mod msg_type {
    pub const HELLO: u8 = 0x01;
    pub const SET_DUTIES: u8 = 0x02;
    pub const HEARTBEAT: u8 = 0x03;
    pub const TARE: u8 = 0x04;
    pub const SET_CALIBRATION: u8 = 0x05;
    pub const GET_CALIBRATION: u8 = 0x06;
    pub const SET_PUMP: u8 = 0x07;
    pub const SET_CONFIG: u8 = 0x08;
    pub const GET_STATS: u8 = 0x09;
    pub const REBOOT: u8 = 0x0A;
    pub const SET_FAN: u8 = 0x0B;
    pub const HELLO_REPLY: u8 = 0x81;
    pub const CALIBRATION: u8 = 0x86;
    pub const STATS: u8 = 0x89;
    pub const ACK: u8 = 0xA0;
    pub const NACK: u8 = 0xA1;
    pub const TELEMETRY: u8 = 0xC0;
}

/// Telemetry status bits beyond the five of `smarod_hal::StatusFlags`.
pub mod status {
    /// The pump output is on.
    pub const PUMP_ON: u16 = 1 << 8;
    /// At least one channel runs on the built-in default calibration.
    pub const CALIBRATION_DEFAULT: u16 = 1 << 9;
    /// A calibration write to EEPROM is in progress.
    pub const EEPROM_BUSY: u16 = 1 << 10;
    /// The fan output is on (its applied duty is above 0).
    pub const FAN_ON: u16 = 1 << 11;
}

/// [`HelloReply::features`] bits.
pub mod feature {
    /// The firmware drives a fan ([`super::Request::SetFan`]); firmware 0.2 on.
    pub const FAN: u8 = 1 << 0;
}

/// Why the firmware refused a frame (the NACK code).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum NackCode {
    /// 1: CRC mismatch.
    Crc,
    /// 2: invalid COBS.
    Cobs,
    /// 3: shorter than header + CRC.
    TooShort,
    /// 4: longer than the frame limit.
    Oversize,
    /// 5: unknown protocol version.
    BadVersion,
    /// 6: unknown message type.
    UnknownType,
    /// 7: wrong body length for the type.
    BadLength,
    /// 8: a value outside its range.
    OutOfRange,
    /// 9: busy (an EEPROM write is in progress).
    Busy,
    /// 10: the load cell has no valid reading.
    SensorFault,
    /// A code this crate does not know.
    Other(u8),
}

impl NackCode {
    /// From the wire byte.
    pub fn from_u8(v: u8) -> Self {
        match v {
            1 => Self::Crc,
            2 => Self::Cobs,
            3 => Self::TooShort,
            4 => Self::Oversize,
            5 => Self::BadVersion,
            6 => Self::UnknownType,
            7 => Self::BadLength,
            8 => Self::OutOfRange,
            9 => Self::Busy,
            10 => Self::SensorFault,
            v => Self::Other(v),
        }
    }

    /// The wire byte.
    pub fn as_u8(self) -> u8 {
        match self {
            Self::Crc => 1,
            Self::Cobs => 2,
            Self::TooShort => 3,
            Self::Oversize => 4,
            Self::BadVersion => 5,
            Self::UnknownType => 6,
            Self::BadLength => 7,
            Self::OutOfRange => 8,
            Self::Busy => 9,
            Self::SensorFault => 10,
            Self::Other(v) => v,
        }
    }

    /// The name used in `docs/protocol-vectors.json`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Crc => "crc",
            Self::Cobs => "cobs",
            Self::TooShort => "too_short",
            Self::Oversize => "oversize",
            Self::BadVersion => "bad_version",
            Self::UnknownType => "unknown_type",
            Self::BadLength => "bad_length",
            Self::OutOfRange => "out_of_range",
            Self::Busy => "busy",
            Self::SensorFault => "sensor_fault",
            Self::Other(_) => "other",
        }
    }
}

impl fmt::Display for NackCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Other(v) => write!(f, "code {v}"),
            c => f.write_str(c.name()),
        }
    }
}

/// Per-cell calibration: tension_µN = (raw − offset) · scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// Raw count at zero tension.
    pub offset_counts: i32,
    /// Micronewtons per count.
    pub scale_un_per_count: f32,
}

/// Firmware safety settings (RAM only; defaults at every start).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FirmwareConfig {
    /// Command watchdog, 50..=5000 ms (default 250).
    pub watchdog_ms: u16,
    /// Duty cap, parts per 10 000 (default 9000).
    pub duty_cap: u16,
    /// Maximum continuous heating time per spring, 100..=600 000 ms (default 20 000).
    pub max_heat_ms: u32,
    /// Duty at or above which heating time counts, 1..=10 000 (default 5000).
    pub heat_threshold: u16,
}

impl Default for FirmwareConfig {
    fn default() -> Self {
        Self {
            watchdog_ms: 250,
            duty_cap: 9000,
            max_heat_ms: 20_000,
            heat_threshold: 5000,
        }
    }
}

/// Host → device messages.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Request {
    /// Asks for [`HelloReply`].
    Hello,
    /// Duties of springs 1..3, parts per 10 000. Feeds the command watchdog.
    SetDuties([u16; 3]),
    /// Feeds the command watchdog.
    Heartbeat,
    /// Tares the cells in the mask (bit i = cell i).
    Tare {
        /// Cells to tare, 1..=7.
        mask: u8,
    },
    /// Sets and stores one cell's calibration (acknowledged once it is in EEPROM).
    SetCalibration {
        /// Cell 0..=2.
        channel: u8,
        /// The calibration.
        calibration: Calibration,
    },
    /// Asks for one cell's calibration.
    GetCalibration {
        /// Cell 0..=2.
        channel: u8,
    },
    /// Switches the pump.
    SetPump(bool),
    /// Sets the safety limits.
    SetConfig(FirmwareConfig),
    /// Asks for [`Stats`].
    GetStats,
    /// Acknowledges, then resets the MCU through its hardware watchdog.
    Reboot,
    /// The fan's duty, parts per 10 000 (0..=10 000). Like the pump: it arms the command
    /// watchdog without feeding it, and a trip switches the fan off and forgets it.
    SetFan(u16),
}

/// The firmware's identity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HelloReply {
    /// Firmware version (major, minor, patch).
    pub firmware_version: [u8; 3],
    /// Protocol version.
    pub protocol_version: u8,
    /// Load-cell / spring channels.
    pub channels: u8,
    /// Telemetry rate, Hz.
    pub telemetry_hz: u16,
    /// Command watchdog, ms.
    pub watchdog_ms: u16,
    /// Duty cap, parts per 10 000.
    pub duty_cap: u16,
    /// MCUSR at start: 1 power-on, 2 external, 4 brown-out, 8 watchdog.
    pub reset_cause: u8,
    /// Bit i: cell i's calibration came from EEPROM.
    pub calibration_stored: u8,
    /// What the firmware drives beyond the springs and the pump ([`feature`] bits). Firmware
    /// 0.1 sends a 13-byte reply without it, read as 0.
    pub features: u8,
}

/// One cell's calibration as the firmware holds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationReply {
    /// Cell 0..=2.
    pub channel: u8,
    /// The calibration in use.
    pub calibration: Calibration,
    /// 0 built-in default, 1 stored in EEPROM, 2 offset changed by a tare (RAM only).
    pub source: u8,
}

/// Firmware receive/transmit counters since its start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[allow(missing_docs)]
pub struct Stats {
    pub rx_frames: u32,
    pub rx_crc: u32,
    pub rx_cobs: u32,
    pub rx_too_short: u32,
    pub rx_oversize: u32,
    pub rx_rejected: u32,
    pub tx_dropped: u32,
    pub rx_overflow: u32,
}

impl Stats {
    /// Every bad frame the firmware saw (framing errors and refused intact frames).
    pub fn rx_errors(&self) -> u32 {
        self.rx_crc + self.rx_cobs + self.rx_too_short + self.rx_oversize + self.rx_rejected
    }
}

/// One telemetry sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Telemetry {
    /// Firmware clock, µs (wraps after 71.6 min).
    pub timestamp_us: u32,
    /// HX711 readings, sign-extended 24-bit counts.
    pub raw_counts: [i32; 3],
    /// Calibrated tensions, µN.
    pub tension_un: [i32; 3],
    /// Applied duties, parts per 10 000 (after cap, watchdog and heat limit).
    pub duty: [u16; 3],
    /// Status bits (0..4 as `StatusFlags`, plus [`status`]).
    pub flags: u16,
    /// Bits 0..2: sensor fault per cell; bits 4..6: heat limit per spring.
    pub channel_faults: u8,
}

/// Device → host messages.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Response {
    /// Answer to [`Request::Hello`].
    Hello(HelloReply),
    /// Answer to [`Request::GetCalibration`].
    Calibration(CalibrationReply),
    /// Answer to [`Request::GetStats`].
    Stats(Stats),
    /// The request of this type (and the header's sequence number) was carried out.
    Ack {
        /// The acknowledged message type.
        ref_type: u8,
    },
    /// Refused. Frame errors come with type 0 and sequence number 0.
    Nack {
        /// The refused message type (0 for a frame error).
        ref_type: u8,
        /// Why.
        code: NackCode,
    },
    /// Sent at the firmware's telemetry rate; the sequence number counts telemetry frames.
    Telemetry(Telemetry),
}

/// Why a payload is not a valid message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum MessageError {
    /// Shorter than the 3-byte header.
    TooShort,
    /// A protocol version other than [`PROTOCOL_VERSION`].
    BadVersion(u8),
    /// A type this direction does not have.
    UnknownType(u8),
    /// The body length does not fit the type.
    BadLength {
        /// The type.
        msg_type: u8,
        /// The body length found.
        len: usize,
    },
}

impl MessageError {
    /// The NACK code the firmware answers this with (for host → device messages).
    pub fn nack_code(self) -> NackCode {
        match self {
            Self::TooShort => NackCode::TooShort,
            Self::BadVersion(_) => NackCode::BadVersion,
            Self::UnknownType(_) => NackCode::UnknownType,
            Self::BadLength { .. } => NackCode::BadLength,
        }
    }
}

impl fmt::Display for MessageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooShort => f.write_str("payload shorter than the 3-byte header"),
            Self::BadVersion(v) => {
                write!(f, "protocol version {v}, expected {PROTOCOL_VERSION}")
            }
            Self::UnknownType(t) => write!(f, "unknown message type 0x{t:02x}"),
            Self::BadLength { msg_type, len } => {
                write!(
                    f,
                    "body of {len} bytes does not fit message type 0x{msg_type:02x}"
                )
            }
        }
    }
}

fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}
fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}
fn i32_at(b: &[u8], i: usize) -> i32 {
    u32_at(b, i) as i32
}
fn f32_at(b: &[u8], i: usize) -> f32 {
    f32::from_bits(u32_at(b, i))
}

fn split(payload: &[u8]) -> Result<(u8, u8, &[u8]), MessageError> {
    if payload.len() < 3 {
        return Err(MessageError::TooShort);
    }
    if payload[0] != PROTOCOL_VERSION {
        return Err(MessageError::BadVersion(payload[0]));
    }
    Ok((payload[1], payload[2], &payload[3..]))
}

fn want(msg_type: u8, body: &[u8], len: usize) -> Result<(), MessageError> {
    if body.len() == len {
        Ok(())
    } else {
        Err(MessageError::BadLength {
            msg_type,
            len: body.len(),
        })
    }
}

/// A payload builder over a fixed buffer.
struct Writer<'a> {
    buf: &'a mut [u8; MAX_PAYLOAD],
    len: usize,
}

impl<'a> Writer<'a> {
    fn new(buf: &'a mut [u8; MAX_PAYLOAD], msg_type: u8, seq: u8) -> Self {
        buf[0] = PROTOCOL_VERSION;
        buf[1] = msg_type;
        buf[2] = seq;
        Self { buf, len: 3 }
    }
    fn bytes(&mut self, b: &[u8]) -> &mut Self {
        self.buf[self.len..self.len + b.len()].copy_from_slice(b);
        self.len += b.len();
        self
    }
    fn u8(&mut self, v: u8) -> &mut Self {
        self.bytes(&[v])
    }
    fn u16(&mut self, v: u16) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }
}

impl Request {
    /// The message type byte.
    pub fn msg_type(&self) -> u8 {
        use msg_type::*;
        match self {
            Request::Hello => HELLO,
            Request::SetDuties(_) => SET_DUTIES,
            Request::Heartbeat => HEARTBEAT,
            Request::Tare { .. } => TARE,
            Request::SetCalibration { .. } => SET_CALIBRATION,
            Request::GetCalibration { .. } => GET_CALIBRATION,
            Request::SetPump(_) => SET_PUMP,
            Request::SetConfig(_) => SET_CONFIG,
            Request::GetStats => GET_STATS,
            Request::Reboot => REBOOT,
            Request::SetFan(_) => SET_FAN,
        }
    }

    /// Writes the payload into `buf`; returns its length.
    pub fn encode(&self, seq: u8, buf: &mut [u8; MAX_PAYLOAD]) -> usize {
        let mut w = Writer::new(buf, self.msg_type(), seq);
        match *self {
            Request::Hello | Request::Heartbeat | Request::GetStats | Request::Reboot => {}
            Request::SetDuties(d) => {
                w.u16(d[0]).u16(d[1]).u16(d[2]);
            }
            Request::Tare { mask } => {
                w.u8(mask);
            }
            Request::SetCalibration {
                channel,
                calibration,
            } => {
                w.u8(channel)
                    .u32(calibration.offset_counts as u32)
                    .u32(calibration.scale_un_per_count.to_bits());
            }
            Request::GetCalibration { channel } => {
                w.u8(channel);
            }
            Request::SetPump(on) => {
                w.u8(u8::from(on));
            }
            Request::SetFan(duty) => {
                w.u16(duty);
            }
            Request::SetConfig(c) => {
                w.u16(c.watchdog_ms)
                    .u16(c.duty_cap)
                    .u32(c.max_heat_ms)
                    .u16(c.heat_threshold);
            }
        }
        w.len
    }

    /// Parses a payload; returns the sequence number and the request.
    pub fn decode(payload: &[u8]) -> Result<(u8, Request), MessageError> {
        use msg_type::*;
        let (t, seq, b) = split(payload)?;
        let r = match t {
            HELLO => want(t, b, 0).map(|_| Request::Hello)?,
            SET_DUTIES => {
                want(t, b, 6)?;
                Request::SetDuties([u16_at(b, 0), u16_at(b, 2), u16_at(b, 4)])
            }
            HEARTBEAT => want(t, b, 0).map(|_| Request::Heartbeat)?,
            TARE => want(t, b, 1).map(|_| Request::Tare { mask: b[0] })?,
            SET_CALIBRATION => {
                want(t, b, 9)?;
                Request::SetCalibration {
                    channel: b[0],
                    calibration: Calibration {
                        offset_counts: i32_at(b, 1),
                        scale_un_per_count: f32_at(b, 5),
                    },
                }
            }
            GET_CALIBRATION => want(t, b, 1).map(|_| Request::GetCalibration { channel: b[0] })?,
            SET_PUMP => want(t, b, 1).map(|_| Request::SetPump(b[0] != 0))?,
            SET_CONFIG => {
                want(t, b, 10)?;
                Request::SetConfig(FirmwareConfig {
                    watchdog_ms: u16_at(b, 0),
                    duty_cap: u16_at(b, 2),
                    max_heat_ms: u32_at(b, 4),
                    heat_threshold: u16_at(b, 8),
                })
            }
            GET_STATS => want(t, b, 0).map(|_| Request::GetStats)?,
            REBOOT => want(t, b, 0).map(|_| Request::Reboot)?,
            SET_FAN => want(t, b, 2).map(|_| Request::SetFan(u16_at(b, 0)))?,
            other => return Err(MessageError::UnknownType(other)),
        };
        Ok((seq, r))
    }
}

impl Response {
    /// The message type byte.
    pub fn msg_type(&self) -> u8 {
        use msg_type::*;
        match self {
            Response::Hello(_) => HELLO_REPLY,
            Response::Calibration(_) => CALIBRATION,
            Response::Stats(_) => STATS,
            Response::Ack { .. } => ACK,
            Response::Nack { .. } => NACK,
            Response::Telemetry(_) => TELEMETRY,
        }
    }

    /// Writes the payload into `buf`; returns its length.
    pub fn encode(&self, seq: u8, buf: &mut [u8; MAX_PAYLOAD]) -> usize {
        let mut w = Writer::new(buf, self.msg_type(), seq);
        match *self {
            Response::Hello(h) => {
                w.bytes(&h.firmware_version)
                    .u8(h.protocol_version)
                    .u8(h.channels)
                    .u16(h.telemetry_hz)
                    .u16(h.watchdog_ms)
                    .u16(h.duty_cap)
                    .u8(h.reset_cause)
                    .u8(h.calibration_stored)
                    .u8(h.features);
            }
            Response::Calibration(c) => {
                w.u8(c.channel)
                    .u32(c.calibration.offset_counts as u32)
                    .u32(c.calibration.scale_un_per_count.to_bits())
                    .u8(c.source);
            }
            Response::Stats(s) => {
                for v in [
                    s.rx_frames,
                    s.rx_crc,
                    s.rx_cobs,
                    s.rx_too_short,
                    s.rx_oversize,
                    s.rx_rejected,
                    s.tx_dropped,
                    s.rx_overflow,
                ] {
                    w.u32(v);
                }
            }
            Response::Ack { ref_type } => {
                w.u8(ref_type);
            }
            Response::Nack { ref_type, code } => {
                w.u8(ref_type).u8(code.as_u8());
            }
            Response::Telemetry(t) => {
                w.u32(t.timestamp_us);
                for v in t.raw_counts {
                    w.u32(v as u32);
                }
                for v in t.tension_un {
                    w.u32(v as u32);
                }
                for v in t.duty {
                    w.u16(v);
                }
                w.u16(t.flags).u8(t.channel_faults);
            }
        }
        w.len
    }

    /// Parses a payload; returns the sequence number and the response.
    pub fn decode(payload: &[u8]) -> Result<(u8, Response), MessageError> {
        use msg_type::*;
        let (t, seq, b) = split(payload)?;
        let r = match t {
            HELLO_REPLY => {
                // 13 bytes from firmware 0.1 (no features byte), 14 from 0.2 on.
                if b.len() != 13 {
                    want(t, b, 14)?;
                }
                Response::Hello(HelloReply {
                    firmware_version: [b[0], b[1], b[2]],
                    protocol_version: b[3],
                    channels: b[4],
                    telemetry_hz: u16_at(b, 5),
                    watchdog_ms: u16_at(b, 7),
                    duty_cap: u16_at(b, 9),
                    reset_cause: b[11],
                    calibration_stored: b[12],
                    features: b.get(13).copied().unwrap_or(0),
                })
            }
            CALIBRATION => {
                want(t, b, 10)?;
                Response::Calibration(CalibrationReply {
                    channel: b[0],
                    calibration: Calibration {
                        offset_counts: i32_at(b, 1),
                        scale_un_per_count: f32_at(b, 5),
                    },
                    source: b[9],
                })
            }
            STATS => {
                want(t, b, 32)?;
                Response::Stats(Stats {
                    rx_frames: u32_at(b, 0),
                    rx_crc: u32_at(b, 4),
                    rx_cobs: u32_at(b, 8),
                    rx_too_short: u32_at(b, 12),
                    rx_oversize: u32_at(b, 16),
                    rx_rejected: u32_at(b, 20),
                    tx_dropped: u32_at(b, 24),
                    rx_overflow: u32_at(b, 28),
                })
            }
            ACK => want(t, b, 1).map(|_| Response::Ack { ref_type: b[0] })?,
            NACK => {
                want(t, b, 2)?;
                Response::Nack {
                    ref_type: b[0],
                    code: NackCode::from_u8(b[1]),
                }
            }
            TELEMETRY => {
                want(t, b, 37)?;
                Response::Telemetry(Telemetry {
                    timestamp_us: u32_at(b, 0),
                    raw_counts: [i32_at(b, 4), i32_at(b, 8), i32_at(b, 12)],
                    tension_un: [i32_at(b, 16), i32_at(b, 20), i32_at(b, 24)],
                    duty: [u16_at(b, 28), u16_at(b, 30), u16_at(b, 32)],
                    flags: u16_at(b, 34),
                    channel_faults: b[36],
                })
            }
            other => return Err(MessageError::UnknownType(other)),
        };
        Ok((seq, r))
    }
}
