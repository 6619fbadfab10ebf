//! Frames: payload + CRC-16/CCITT-FALSE (little-endian) → COBS → 0x00 delimiter, and the
//! [`FrameAccumulator`] that drains a byte stream into frames without allocation.

use core::fmt;

use crate::cobs;

/// The CRC of every frame: CRC-16/CCITT-FALSE (catalogued as CRC-16/IBM-3740): polynomial
/// 0x1021, initial value 0xFFFF, no reflection, no final xor; check value 0x29B1.
pub const CRC: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// Largest payload (header + body), bytes.
pub const MAX_PAYLOAD: usize = 56;
/// Largest frame between two delimiters (COBS of payload + CRC).
pub const MAX_ENCODED: usize = cobs::max_encoded_len(MAX_PAYLOAD + 2);
/// Largest frame on the wire, delimiter included.
pub const MAX_WIRE: usize = MAX_ENCODED + 1;
/// Shortest payload: version, type, sequence number.
pub const MIN_PAYLOAD: usize = 3;

/// Why a frame was rejected. The numbers are the firmware's NACK codes 1..=4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum FrameError {
    /// The CRC does not match the payload.
    Crc,
    /// The bytes between two delimiters are not valid COBS.
    Cobs,
    /// Shorter than a header and a CRC.
    TooShort,
    /// Longer than [`MAX_ENCODED`] bytes before the delimiter.
    Oversize,
}

impl FrameError {
    /// The NACK code the firmware answers this error with.
    pub fn code(self) -> u8 {
        match self {
            FrameError::Crc => 1,
            FrameError::Cobs => 2,
            FrameError::TooShort => 3,
            FrameError::Oversize => 4,
        }
    }

    /// The name used in `docs/protocol-vectors.json`.
    pub fn name(self) -> &'static str {
        match self {
            FrameError::Crc => "crc",
            FrameError::Cobs => "cobs",
            FrameError::TooShort => "too_short",
            FrameError::Oversize => "oversize",
        }
    }
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            FrameError::Crc => "CRC mismatch",
            FrameError::Cobs => "invalid COBS",
            FrameError::TooShort => "frame shorter than header + CRC (5 bytes)",
            FrameError::Oversize => "frame longer than 59 bytes",
        };
        f.write_str(s)
    }
}

/// Writes the wire form of `payload` (delimiter included) into `out` and returns its length;
/// `None` if the payload is empty, longer than [`MAX_PAYLOAD`], or `out` is too small.
pub fn encode(payload: &[u8], out: &mut [u8]) -> Option<usize> {
    if payload.is_empty() || payload.len() > MAX_PAYLOAD {
        return None;
    }
    let mut raw = [0u8; MAX_PAYLOAD + 2];
    raw[..payload.len()].copy_from_slice(payload);
    let crc = CRC.checksum(payload).to_le_bytes();
    raw[payload.len()..payload.len() + 2].copy_from_slice(&crc);
    let body_cap = out.len().checked_sub(1)?;
    let n = cobs::encode(&raw[..payload.len() + 2], &mut out[..body_cap])?;
    out[n] = 0;
    Some(n + 1)
}

/// What one byte did to the accumulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// Consumed; no frame ended (empty frames between two delimiters are skipped).
    Consumed,
    /// A valid frame ended: its payload is [`FrameAccumulator::payload`], this long.
    Frame(usize),
    /// A bad frame ended, or the frame overflowed (the rest of it up to the next delimiter
    /// is then discarded: the accumulator resynchronises on the next 0x00).
    Error(FrameError),
}

/// The result of [`FrameAccumulator::feed`].
#[derive(Debug, PartialEq, Eq)]
pub enum FeedResult<'a, 'b> {
    /// All input consumed, no frame ended.
    Consumed,
    /// A valid frame, and the input not consumed yet.
    Success {
        /// The frame's payload (header + body).
        payload: &'a [u8],
        /// Input after the frame's delimiter.
        remaining: &'b [u8],
    },
    /// A bad frame, and the input not consumed yet.
    Error {
        /// What was wrong.
        error: FrameError,
        /// Input after the byte that ended the bad frame.
        remaining: &'b [u8],
    },
}

/// Drains a byte stream into frames without allocation (postcard's `CobsAccumulator`
/// pattern). `N` is the largest encoded frame kept; the default fits every smarod frame.
#[derive(Debug, Clone)]
pub struct FrameAccumulator<const N: usize = MAX_ENCODED> {
    buf: [u8; N],
    len: usize,
    overflow: bool,
    payload_len: usize,
}

impl<const N: usize> Default for FrameAccumulator<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> FrameAccumulator<N> {
    /// An empty accumulator.
    pub const fn new() -> Self {
        Self {
            buf: [0; N],
            len: 0,
            overflow: false,
            payload_len: 0,
        }
    }

    /// Drops a partial frame.
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflow = false;
    }

    /// The payload of the last [`Event::Frame`].
    pub fn payload(&self) -> &[u8] {
        &self.buf[..self.payload_len]
    }

    /// Feeds one byte.
    pub fn push(&mut self, byte: u8) -> Event {
        if byte != 0 {
            if self.overflow {
                return Event::Consumed;
            }
            if self.len >= N {
                self.overflow = true;
                self.len = 0;
                return Event::Error(FrameError::Oversize);
            }
            self.buf[self.len] = byte;
            self.len += 1;
            return Event::Consumed;
        }
        if self.overflow {
            self.overflow = false;
            self.len = 0;
            return Event::Consumed;
        }
        let n = core::mem::take(&mut self.len);
        if n == 0 {
            return Event::Consumed;
        }
        let Some(d) = cobs::decode_in_place(&mut self.buf[..n]) else {
            return Event::Error(FrameError::Cobs);
        };
        if d < MIN_PAYLOAD + 2 {
            return Event::Error(FrameError::TooShort);
        }
        let plen = d - 2;
        let want = u16::from_le_bytes([self.buf[plen], self.buf[plen + 1]]);
        if CRC.checksum(&self.buf[..plen]) != want {
            return Event::Error(FrameError::Crc);
        }
        self.payload_len = plen;
        Event::Frame(plen)
    }

    /// Feeds bytes until a frame ends (good or bad) or the input is used up.
    pub fn feed<'a, 'b>(&'a mut self, input: &'b [u8]) -> FeedResult<'a, 'b> {
        for (i, &b) in input.iter().enumerate() {
            match self.push(b) {
                Event::Consumed => {}
                Event::Frame(len) => {
                    return FeedResult::Success {
                        payload: &self.buf[..len],
                        remaining: &input[i + 1..],
                    };
                }
                Event::Error(error) => {
                    return FeedResult::Error {
                        error,
                        remaining: &input[i + 1..],
                    };
                }
            }
        }
        FeedResult::Consumed
    }
}
