//! Consistent Overhead Byte Stuffing: removes every 0x00 from a buffer so that 0x00 can
//! delimit frames. Byte-for-byte the same as the firmware's `cobs.cpp`.

/// Largest encoded size of `len` bytes (no delimiter).
pub const fn max_encoded_len(len: usize) -> usize {
    len + len / 254 + 1
}

/// Encodes `input` into `out`; returns the encoded length, or `None` if `out` is too small.
pub fn encode(input: &[u8], out: &mut [u8]) -> Option<usize> {
    if out.len() < max_encoded_len(input.len()) {
        return None;
    }
    let mut code_at = 0;
    let mut o = 1;
    let mut code: u8 = 1;
    for &b in input {
        if b == 0 {
            out[code_at] = code;
            code_at = o;
            o += 1;
            code = 1;
        } else {
            out[o] = b;
            o += 1;
            code += 1;
            if code == 0xFF {
                out[code_at] = code;
                code_at = o;
                o += 1;
                code = 1;
            }
        }
    }
    out[code_at] = code;
    Some(o)
}

/// Decodes `buf` in place (without the delimiter); returns the decoded length, or `None` if it
/// is not valid COBS (a 0x00 inside, a block running past the end).
pub fn decode_in_place(buf: &mut [u8]) -> Option<usize> {
    let len = buf.len();
    let mut i = 0;
    let mut o = 0;
    while i < len {
        let code = buf[i];
        i += 1;
        if code == 0 {
            return None;
        }
        for _ in 1..code {
            if i >= len || buf[i] == 0 {
                return None;
            }
            buf[o] = buf[i];
            o += 1;
            i += 1;
        }
        if code != 0xFF && i < len {
            buf[o] = 0;
            o += 1;
        }
    }
    Some(o)
}
