#include "messages.h"

#include <string.h>

namespace smarod {

// avr-gcc and x86 both store float as IEEE 754 binary32, little-endian.
void put_f32(uint8_t *p, float v) {
    uint32_t bits;
    memcpy(&bits, &v, sizeof bits);
    put_u32(p, bits);
}

float get_f32(const uint8_t *p) {
    uint32_t bits = get_u32(p);
    float v;
    memcpy(&v, &bits, sizeof v);
    return v;
}

size_t pack_header(uint8_t *out, uint8_t type, uint8_t seq) {
    out[0] = kProtocolVersion;
    out[1] = type;
    out[2] = seq;
    return 3;
}

size_t pack_hello_reply(uint8_t *out, uint8_t seq, const HelloReply &m) {
    size_t n = pack_header(out, kMsgHelloReply, seq);
    uint8_t *b = out + n;
    b[0] = m.fw_major;
    b[1] = m.fw_minor;
    b[2] = m.fw_patch;
    b[3] = m.protocol_version;
    b[4] = m.channels;
    put_u16(b + 5, m.telemetry_hz);
    put_u16(b + 7, m.watchdog_ms);
    put_u16(b + 9, m.duty_cap);
    b[11] = m.reset_cause;
    b[12] = m.calibration_stored;
    b[13] = m.features;
    return n + kLenHelloReply;
}

size_t pack_calibration(uint8_t *out, uint8_t seq, const CalibrationReply &m) {
    size_t n = pack_header(out, kMsgCalibration, seq);
    uint8_t *b = out + n;
    b[0] = m.channel;
    put_u32(b + 1, static_cast<uint32_t>(m.cal.offset_counts));
    put_f32(b + 5, m.cal.scale_un_per_count);
    b[9] = m.source;
    return n + kLenCalibration;
}

size_t pack_stats(uint8_t *out, uint8_t seq, const Stats &m) {
    size_t n = pack_header(out, kMsgStats, seq);
    uint8_t *b = out + n;
    const uint32_t v[8] = {m.rx_frames,   m.rx_crc,      m.rx_cobs,    m.rx_too_short,
                           m.rx_oversize, m.rx_rejected, m.tx_dropped, m.rx_overflow};
    for (uint8_t i = 0; i < 8; ++i) {
        put_u32(b + 4 * i, v[i]);
    }
    return n + kLenStats;
}

size_t pack_ack(uint8_t *out, uint8_t seq, uint8_t ref_type) {
    size_t n = pack_header(out, kMsgAck, seq);
    out[n] = ref_type;
    return n + kLenAck;
}

size_t pack_nack(uint8_t *out, uint8_t seq, uint8_t ref_type, uint8_t code) {
    size_t n = pack_header(out, kMsgNack, seq);
    out[n] = ref_type;
    out[n + 1] = code;
    return n + kLenNack;
}

size_t pack_telemetry(uint8_t *out, uint8_t seq, const Telemetry &m) {
    size_t n = pack_header(out, kMsgTelemetry, seq);
    uint8_t *b = out + n;
    put_u32(b, m.timestamp_us);
    for (uint8_t i = 0; i < 3; ++i) {
        put_u32(b + 4 + 4 * i, static_cast<uint32_t>(m.raw_counts[i]));
        put_u32(b + 16 + 4 * i, static_cast<uint32_t>(m.tension_un[i]));
        put_u16(b + 28 + 2 * i, m.duty[i]);
    }
    put_u16(b + 34, m.flags);
    b[36] = m.channel_faults;
    return n + kLenTelemetry;
}

}  // namespace smarod
