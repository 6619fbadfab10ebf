#include "frame.h"

#include "cobs.h"
#include "crc16.h"

namespace smarod {

size_t frame_encode(const uint8_t *payload, size_t len, uint8_t *out, size_t cap) {
    if (len == 0 || len > kMaxPayload) {
        return 0;
    }
    uint8_t raw[kMaxPayload + 2];
    for (size_t i = 0; i < len; ++i) {
        raw[i] = payload[i];
    }
    uint16_t crc = crc16(payload, len);
    raw[len] = static_cast<uint8_t>(crc & 0xFF);
    raw[len + 1] = static_cast<uint8_t>(crc >> 8);
    if (cap < 1) {
        return 0;
    }
    size_t n = cobs_encode(raw, len + 2, out, cap - 1);
    if (n == 0) {
        return 0;
    }
    out[n] = 0;
    return n + 1;
}

FrameDecoder::Status FrameDecoder::feed(uint8_t byte) {
    if (byte != 0) {
        if (overflow_) {
            return kNeedMore;
        }
        if (len_ >= kMaxEncoded) {
            overflow_ = true;
            len_ = 0;
            error_ = kFrameOversize;
            return kError;
        }
        buf_[len_++] = byte;
        return kNeedMore;
    }
    // Delimiter.
    if (overflow_) {
        overflow_ = false;
        len_ = 0;
        return kNeedMore;  // the oversized frame was reported when it overflowed
    }
    uint8_t n = len_;
    len_ = 0;
    if (n == 0) {
        return kNeedMore;
    }
    int d = cobs_decode(buf_, n, buf_, sizeof buf_);
    if (d < 0) {
        error_ = kFrameCobs;
        return kError;
    }
    if (d < kMinPayload + 2) {
        error_ = kFrameTooShort;
        return kError;
    }
    uint8_t plen = static_cast<uint8_t>(d - 2);
    uint16_t want = static_cast<uint16_t>(buf_[plen] | (static_cast<uint16_t>(buf_[plen + 1]) << 8));
    if (crc16(buf_, plen) != want) {
        error_ = kFrameCrc;
        return kError;
    }
    payload_len_ = plen;
    error_ = kFrameOk;
    return kFrame;
}

}  // namespace smarod
