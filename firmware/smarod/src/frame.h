// Framing: payload + CRC-16/CCITT-FALSE (little-endian) -> COBS -> 0x00 delimiter.
// See docs/protocol.md.
#ifndef SMAROD_FRAME_H
#define SMAROD_FRAME_H

#include <stddef.h>
#include <stdint.h>

namespace smarod {

// Largest payload (header + body) in bytes.
static const uint8_t kMaxPayload = 56;
// Largest frame between two delimiters: COBS of payload + 2 CRC bytes.
static const uint8_t kMaxEncoded = kMaxPayload + 2 + 1;
// Largest frame on the wire including the delimiter.
static const uint8_t kMaxWire = kMaxEncoded + 1;
// Shortest payload: version, type, sequence number.
static const uint8_t kMinPayload = 3;

// Frame-level errors (the NACK codes 1..4 of docs/protocol.md use the same numbers).
enum FrameError : uint8_t {
    kFrameOk = 0,
    kFrameCrc = 1,
    kFrameCobs = 2,
    kFrameTooShort = 3,
    kFrameOversize = 4,
};

// Writes the wire form of `payload` (delimiter included) into `out`. Returns its length, or 0
// if the payload is empty, longer than kMaxPayload, or `out` is too small.
size_t frame_encode(const uint8_t *payload, size_t len, uint8_t *out, size_t cap);

// Drains a byte stream into frames without allocation. Feed bytes one at a time; a 0x00 ends
// a frame. After an oversized frame it discards bytes up to the next 0x00 (resynchronises).
class FrameDecoder {
  public:
    enum Status : uint8_t {
        kNeedMore = 0,  // byte consumed, no frame yet (empty frames are skipped silently)
        kFrame,         // a valid frame: payload() / payload_len()
        kError,         // a bad frame ended (or overflowed): error()
    };

    FrameDecoder() : len_(0), overflow_(false), payload_len_(0), error_(kFrameOk) {}

    Status feed(uint8_t byte);

    const uint8_t *payload() const { return buf_; }
    uint8_t payload_len() const { return payload_len_; }
    FrameError error() const { return error_; }
    void reset() {
        len_ = 0;
        overflow_ = false;
    }

  private:
    uint8_t buf_[kMaxEncoded];
    uint8_t len_;
    bool overflow_;
    uint8_t payload_len_;
    FrameError error_;
};

}  // namespace smarod

#endif
