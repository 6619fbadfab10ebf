// Message types, bodies and error codes of protocol version 1 (docs/protocol.md).
// Every multi-byte field is little-endian.
#ifndef SMAROD_MESSAGES_H
#define SMAROD_MESSAGES_H

#include <stddef.h>
#include <stdint.h>

namespace smarod {

static const uint8_t kProtocolVersion = 1;
static const uint8_t kFirmwareMajor = 0;
static const uint8_t kFirmwareMinor = 2;
static const uint8_t kFirmwarePatch = 0;
static const uint8_t kChannels = 3;

// Duties travel as parts per 10 000 (0.01 % steps).
static const uint16_t kDutyFull = 10000;

enum MsgType : uint8_t {
    // host -> device
    kMsgHello = 0x01,
    kMsgSetDuties = 0x02,
    kMsgHeartbeat = 0x03,
    kMsgTare = 0x04,
    kMsgSetCalibration = 0x05,
    kMsgGetCalibration = 0x06,
    kMsgSetPump = 0x07,
    kMsgSetConfig = 0x08,
    kMsgGetStats = 0x09,
    kMsgReboot = 0x0A,
    kMsgSetFan = 0x0B,
    // device -> host
    kMsgHelloReply = 0x81,
    kMsgCalibration = 0x86,
    kMsgStats = 0x89,
    kMsgAck = 0xA0,
    kMsgNack = 0xA1,
    kMsgTelemetry = 0xC0,
};

// NACK codes. 1..4 are frame errors (sent with sequence number 0 and type 0, since the frame
// cannot be trusted); 5.. answer a frame that arrived intact.
enum NackCode : uint8_t {
    kNackCrc = 1,
    kNackCobs = 2,
    kNackTooShort = 3,
    kNackOversize = 4,
    kNackBadVersion = 5,
    kNackUnknownType = 6,
    kNackBadLength = 7,
    kNackOutOfRange = 8,
    kNackBusy = 9,
    kNackSensorFault = 10,
};

// Telemetry status flags (the first five are the bits of the host's StatusFlags).
enum StatusBit : uint16_t {
    kStatusWatchdogTripped = 1u << 0,
    kStatusHeatLimit = 1u << 1,
    kStatusSensorFault = 1u << 2,
    kStatusOverrun = 1u << 3,
    kStatusDutyCapped = 1u << 4,
    kStatusPumpOn = 1u << 8,
    kStatusCalibrationDefault = 1u << 9,
    kStatusEepromBusy = 1u << 10,
    kStatusFanOn = 1u << 11,
};

// Body lengths of the fixed-size messages.
static const uint8_t kLenSetDuties = 6;
static const uint8_t kLenTare = 1;
static const uint8_t kLenSetCalibration = 9;
static const uint8_t kLenGetCalibration = 1;
static const uint8_t kLenSetPump = 1;
static const uint8_t kLenSetConfig = 10;
static const uint8_t kLenSetFan = 2;
static const uint8_t kLenHelloReply = 14;
static const uint8_t kLenCalibration = 10;
static const uint8_t kLenStats = 32;
static const uint8_t kLenAck = 1;
static const uint8_t kLenNack = 2;
static const uint8_t kLenTelemetry = 37;

struct HelloReply {
    uint8_t fw_major, fw_minor, fw_patch;
    uint8_t protocol_version;
    uint8_t channels;
    uint16_t telemetry_hz;
    uint16_t watchdog_ms;
    uint16_t duty_cap;
    uint8_t reset_cause;        // MCUSR bits: 1 power-on, 2 external, 4 brown-out, 8 watchdog
    uint8_t calibration_stored; // bit i: channel i's calibration came from EEPROM
    uint8_t features;           // bit 0: a fan output (kFeatureFan)
};

// HELLO_REPLY features.
static const uint8_t kFeatureFan = 1u << 0;

struct Calibration {
    int32_t offset_counts;
    float scale_un_per_count;  // micronewtons per count
};

struct CalibrationReply {
    uint8_t channel;
    Calibration cal;
    uint8_t source;  // 0 built-in default, 1 EEPROM / set by the host
};

struct Config {
    uint16_t watchdog_ms;     // 50..5000
    uint16_t duty_cap;        // 0..10000
    uint32_t max_heat_ms;     // 100..600000
    uint16_t heat_threshold;  // 1..10000: duty at or above which heating time counts
};

struct Stats {
    uint32_t rx_frames;     // intact frames received
    uint32_t rx_crc;        // frames with a bad CRC
    uint32_t rx_cobs;       // frames with bad COBS
    uint32_t rx_too_short;  // frames shorter than a header + CRC
    uint32_t rx_oversize;   // frames longer than the limit
    uint32_t rx_rejected;   // intact frames refused with a NACK (version, type, length, range)
    uint32_t tx_dropped;    // frames not sent because the transmit buffer was full
    uint32_t rx_overflow;   // bytes lost because the receive buffer was full
};

struct Telemetry {
    uint32_t timestamp_us;
    int32_t raw_counts[3];
    int32_t tension_un[3];
    uint16_t duty[3];
    uint16_t flags;
    uint8_t channel_faults;  // bits 0..2 sensor fault per channel, bits 4..6 heat limit
};

// Little-endian helpers.
inline void put_u16(uint8_t *p, uint16_t v) {
    p[0] = static_cast<uint8_t>(v);
    p[1] = static_cast<uint8_t>(v >> 8);
}
inline void put_u32(uint8_t *p, uint32_t v) {
    p[0] = static_cast<uint8_t>(v);
    p[1] = static_cast<uint8_t>(v >> 8);
    p[2] = static_cast<uint8_t>(v >> 16);
    p[3] = static_cast<uint8_t>(v >> 24);
}
inline uint16_t get_u16(const uint8_t *p) {
    return static_cast<uint16_t>(p[0] | (static_cast<uint16_t>(p[1]) << 8));
}
inline uint32_t get_u32(const uint8_t *p) {
    return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
           (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}
void put_f32(uint8_t *p, float v);
float get_f32(const uint8_t *p);

// Writes header + body of each device message into `out` (kMaxPayload bytes); returns the
// payload length.
size_t pack_header(uint8_t *out, uint8_t type, uint8_t seq);
size_t pack_hello_reply(uint8_t *out, uint8_t seq, const HelloReply &m);
size_t pack_calibration(uint8_t *out, uint8_t seq, const CalibrationReply &m);
size_t pack_stats(uint8_t *out, uint8_t seq, const Stats &m);
size_t pack_ack(uint8_t *out, uint8_t seq, uint8_t ref_type);
size_t pack_nack(uint8_t *out, uint8_t seq, uint8_t ref_type, uint8_t code);
size_t pack_telemetry(uint8_t *out, uint8_t seq, const Telemetry &m);

}  // namespace smarod

#endif
