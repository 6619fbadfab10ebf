// The firmware application: drains the serial line into frames, answers the host, reads the
// three HX711s, runs the safety logic, drives the outputs and sends telemetry at a fixed rate.
// Platform-free: it talks to the hardware only through board.h.
#ifndef SMAROD_APP_H
#define SMAROD_APP_H

#include <stdint.h>

#include "calibration.h"
#include "frame.h"
#include "messages.h"
#include "safety.h"

namespace smarod {

static const uint16_t kTelemetryHz = 50;
static const uint32_t kTelemetryPeriodUs = 1000000UL / kTelemetryHz;
// A channel without a reading for this long is a sensor fault (HX711 runs at 10 or 80 Hz).
static const uint32_t kSensorTimeoutMs = 200;
static const uint8_t kTareSamples = 4;
// The fan's software PWM period (50 Hz: a small DC fan's rotor smooths it; the loop's pass
// time, well under 1 ms, is its resolution).
static const uint32_t kFanPeriodUs = 20000;
// A fan on A1 is fitted: `make FAN=1` (build/smarod-fan.elf), or SMAROD_FAN_FITTED 1 in the
// sketch. The firmware cannot see whether a fan is wired; the build says so, and HELLO reports
// it. Without one, SET_FAN accepts only 0.
#ifndef SMAROD_FAN_FITTED
#define SMAROD_FAN_FITTED 0
#endif
static const bool kFanFitted = SMAROD_FAN_FITTED != 0;
// Telemetry is sent only while this much transmit room stays free for replies.
static const uint8_t kReplyReserve = 24;
// Answers waiting for room in the transmit queue (a burst of requests is answered in order,
// never dropped silently; beyond this many, answers are dropped and counted in tx_dropped).
static const uint8_t kReplyQueueLen = 32;

// One answer, kept as what is needed to build it when the transmit queue has room.
struct PendingReply {
    uint8_t type;  // kMsgAck, kMsgNack, kMsgHelloReply, kMsgCalibration, kMsgStats
    uint8_t seq;
    uint8_t a;     // ACK/NACK: the type answered; CALIBRATION: the channel
    uint8_t b;     // NACK: the code
};

struct App {
    FrameDecoder decoder;
    Safety safety;
    Calibration cal[3];         // in use (RAM): a TARE changes the offset here only
    Calibration stored_cal[3];  // as in EEPROM (or the defaults): SET_CALIBRATION writes these
    uint8_t cal_source[3];      // 0 default, 1 stored in EEPROM, 2 offset changed by tare
    Stats stats;

    int32_t raw[3];
    int32_t history[3][kTareSamples];
    uint8_t history_len[3];
    uint8_t history_pos[3];
    uint32_t last_sample_ms[3];
    bool sensor_fault[3];

    uint32_t last_us;
    uint32_t us_rem;
    uint32_t now_ms;
    uint32_t next_telemetry_us;
    uint8_t telemetry_seq;
    bool overrun;

    // Background EEPROM write of the calibration image, acknowledged when it is done.
    uint8_t eeprom_image[kCalImageLen];
    uint8_t eeprom_pos;
    uint8_t eeprom_ack_seq;
    bool eeprom_ack_pending;  // a write is in progress (or its last byte is settling)
    uint8_t cal_stored_mask;  // channels set by the host and kept in EEPROM

    PendingReply replies[kReplyQueueLen];
    uint8_t reply_head;  // next to send
    uint8_t reply_len;   // waiting

    bool reboot_pending;
    bool fan_fitted;  // kFanFitted (the host tests set it)
};

void app_init(App &app);
// One pass of the main loop. Never blocks.
void app_poll(App &app);
// Handles one received byte (app_poll calls it for every byte the UART delivered).
void app_feed_byte(App &app, uint8_t byte);
// The fan pin's level at `now_us` for a duty in parts per 10 000: on for the first
// duty / 10 000 of every kFanPeriodUs.
bool fan_level(uint16_t duty, uint32_t now_us);

}  // namespace smarod

#endif
