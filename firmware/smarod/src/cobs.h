// Consistent Overhead Byte Stuffing (Cheshire & Baker, 1999): removes every 0x00 from a
// buffer so that 0x00 can delimit frames. Overhead: one byte per started 254 bytes.
#ifndef SMAROD_COBS_H
#define SMAROD_COBS_H

#include <stddef.h>
#include <stdint.h>

namespace smarod {

// Largest encoded size of `len` input bytes (no delimiter).
inline size_t cobs_max_encoded_len(size_t len) { return len + len / 254 + 1; }

// Encodes `len` bytes of `in` into `out` (capacity `cap`). Returns the encoded length, or 0
// if `out` is too small. The output holds no 0x00 and no delimiter.
size_t cobs_encode(const uint8_t *in, size_t len, uint8_t *out, size_t cap);

// Decodes `len` encoded bytes (without the delimiter) into `out` (capacity `cap`; `out` may be
// `in` itself: decoding never writes ahead of what it has read). Returns the decoded length,
// or -1 if the input is not valid COBS (a 0x00 inside, a code that runs past the end) or
// `out` is too small.
int cobs_decode(const uint8_t *in, size_t len, uint8_t *out, size_t cap);

}  // namespace smarod

#endif
