// Host unit tests of the firmware's protocol and safety logic, compiled with g++ and run
// against docs/protocol-vectors.json (the file the Rust tests read too).
// Usage: host-tests PATH/TO/protocol-vectors.json. Prints "N passed, N failed".
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "app.h"
#include "board_fake.h"
#include "calibration.h"
#include "cobs.h"
#include "crc16.h"
#include "json.h"
#include "frame.h"
#include "messages.h"
#include "safety.h"

using namespace smarod;

namespace {

int g_passed = 0;
int g_failed = 0;
bool g_case_ok = true;
std::string g_case;

void begin(const std::string &name) {
    g_case = name;
    g_case_ok = true;
}
void end() {
    if (g_case_ok) {
        ++g_passed;
    } else {
        ++g_failed;
    }
}

#define CHECK(cond)                                                                   \
    do {                                                                              \
        if (!(cond)) {                                                                \
            printf("FAIL %s: %s (line %d)\n", g_case.c_str(), #cond, __LINE__);       \
            g_case_ok = false;                                                        \
        }                                                                             \
    } while (0)

std::vector<uint8_t> hex(const Json &v) {
    std::vector<uint8_t> out;
    const std::string &s = v.str;
    for (size_t i = 0; i + 1 < s.size(); i += 2) {
        out.push_back(static_cast<uint8_t>(strtol(s.substr(i, 2).c_str(), nullptr, 16)));
    }
    return out;
}

std::string to_hex(const std::vector<uint8_t> &b) {
    std::string s;
    char buf[3];
    for (uint8_t x : b) {
        snprintf(buf, sizeof buf, "%02x", x);
        s += buf;
    }
    return s;
}

// A fresh device: blank EEPROM, power-on reset, clock at 0, a fan fitted (the vectors are
// those of `make FAN=1`'s firmware).
struct Device {
    FakeBoard board;
    App app;
    Device() {
        g_board = &board;
        app_init(app);
        app.fan_fitted = true;
    }
    void feed(const std::vector<uint8_t> &bytes) {
        for (uint8_t b : bytes) {
            board.rx.push_back(b);
        }
        // Enough passes for a background EEPROM write (one byte per pass) to finish.
        for (int i = 0; i < 64; ++i) {
            app_poll(app);
        }
    }
    void reset() {  // same EEPROM, new RAM
        g_board = &board;
        app_init(app);
    }
};

std::vector<std::vector<uint8_t>> decode_all(const std::vector<uint8_t> &wire,
                                             std::vector<int> *errors) {
    FrameDecoder d;
    std::vector<std::vector<uint8_t>> out;
    for (uint8_t b : wire) {
        FrameDecoder::Status st = d.feed(b);
        if (st == FrameDecoder::kFrame) {
            out.push_back(std::vector<uint8_t>(d.payload(), d.payload() + d.payload_len()));
            if (errors) errors->push_back(0);
        } else if (st == FrameDecoder::kError) {
            out.push_back(std::vector<uint8_t>());
            if (errors) errors->push_back(d.error());
        }
    }
    return out;
}

const char *frame_error_name(int e) {
    switch (e) {
    case kFrameCrc: return "crc";
    case kFrameCobs: return "cobs";
    case kFrameTooShort: return "too_short";
    case kFrameOversize: return "oversize";
    default: return "none";
    }
}

// Builds a device message payload from the vector's fields with the firmware's own packers.
std::vector<uint8_t> pack_from(const std::string &name, uint8_t seq, const Json &m) {
    uint8_t p[kMaxPayload];
    size_t n = 0;
    if (name == "hello_reply") {
        HelloReply h;
        h.fw_major = static_cast<uint8_t>(m["firmware_version"][0].as_int());
        h.fw_minor = static_cast<uint8_t>(m["firmware_version"][1].as_int());
        h.fw_patch = static_cast<uint8_t>(m["firmware_version"][2].as_int());
        h.protocol_version = static_cast<uint8_t>(m["protocol_version"].as_int());
        h.channels = static_cast<uint8_t>(m["channels"].as_int());
        h.telemetry_hz = static_cast<uint16_t>(m["telemetry_hz"].as_int());
        h.watchdog_ms = static_cast<uint16_t>(m["watchdog_ms"].as_int());
        h.duty_cap = static_cast<uint16_t>(m["duty_cap"].as_int());
        h.reset_cause = static_cast<uint8_t>(m["reset_cause"].as_int());
        h.calibration_stored = static_cast<uint8_t>(m["calibration_stored"].as_int());
        h.features = static_cast<uint8_t>(m["features"].as_int());
        n = pack_hello_reply(p, seq, h);
    } else if (name == "calibration") {
        CalibrationReply r;
        r.channel = static_cast<uint8_t>(m["channel"].as_int());
        r.cal.offset_counts = static_cast<int32_t>(m["offset_counts"].as_int());
        r.cal.scale_un_per_count = static_cast<float>(m["scale_un_per_count"].num);
        r.source = static_cast<uint8_t>(m["source"].as_int());
        n = pack_calibration(p, seq, r);
    } else if (name == "stats") {
        Stats s;
        s.rx_frames = static_cast<uint32_t>(m["rx_frames"].as_int());
        s.rx_crc = static_cast<uint32_t>(m["rx_crc"].as_int());
        s.rx_cobs = static_cast<uint32_t>(m["rx_cobs"].as_int());
        s.rx_too_short = static_cast<uint32_t>(m["rx_too_short"].as_int());
        s.rx_oversize = static_cast<uint32_t>(m["rx_oversize"].as_int());
        s.rx_rejected = static_cast<uint32_t>(m["rx_rejected"].as_int());
        s.tx_dropped = static_cast<uint32_t>(m["tx_dropped"].as_int());
        s.rx_overflow = static_cast<uint32_t>(m["rx_overflow"].as_int());
        n = pack_stats(p, seq, s);
    } else if (name == "ack") {
        n = pack_ack(p, seq, static_cast<uint8_t>(m["ref_type"].as_int()));
    } else if (name == "nack") {
        n = pack_nack(p, seq, static_cast<uint8_t>(m["ref_type"].as_int()),
                      static_cast<uint8_t>(m["code"].as_int()));
    } else if (name == "telemetry") {
        Telemetry t;
        t.timestamp_us = static_cast<uint32_t>(m["timestamp_us"].as_int());
        for (int i = 0; i < 3; ++i) {
            t.raw_counts[i] = static_cast<int32_t>(m["raw_counts"][i].as_int());
            t.tension_un[i] = static_cast<int32_t>(m["tension_un"][i].as_int());
            t.duty[i] = static_cast<uint16_t>(m["duty"][i].as_int());
        }
        t.flags = static_cast<uint16_t>(m["flags"].as_int());
        t.channel_faults = static_cast<uint8_t>(m["channel_faults"].as_int());
        n = pack_telemetry(p, seq, t);
    }
    return std::vector<uint8_t>(p, p + n);
}

void test_vectors(const Json &v) {
    begin("crc_check_value_is_29b1");
    std::vector<uint8_t> check = hex(v["crc"]["check_input"]);
    CHECK(crc16(check.data(), check.size()) == v["crc"]["check"].as_int());
    CHECK(crc16(check.data(), check.size()) == 0x29B1);
    CHECK(v["crc"]["name"].str == "CRC-16/CCITT-FALSE");
    end();

    for (const Json &c : v["cobs"].arr) {
        begin("cobs " + c["decoded"].str.substr(0, 16));
        std::vector<uint8_t> dec = hex(c["decoded"]);
        std::vector<uint8_t> enc = hex(c["encoded"]);
        std::vector<uint8_t> out(cobs_max_encoded_len(dec.size()));
        size_t n = cobs_encode(dec.data(), dec.size(), out.data(), out.size());
        out.resize(n);
        CHECK(out == enc);
        std::vector<uint8_t> back(enc.size() + 1);
        int d = cobs_decode(enc.data(), enc.size(), back.data(), back.size());
        CHECK(d >= 0 && static_cast<size_t>(d) == dec.size());
        back.resize(d < 0 ? 0 : static_cast<size_t>(d));
        CHECK(back == dec);
        end();
    }

    for (const Json &f : v["frames"].arr) {
        std::string name = f["name"].str;
        begin("frame " + f["direction"].str + " " + name);
        std::vector<uint8_t> payload = hex(f["payload"]);
        std::vector<uint8_t> wire = hex(f["wire"]);
        uint8_t out[kMaxWire];
        size_t n = frame_encode(payload.data(), payload.size(), out, sizeof out);
        CHECK(std::vector<uint8_t>(out, out + n) == wire);
        std::vector<int> errs;
        std::vector<std::vector<uint8_t>> got = decode_all(wire, &errs);
        CHECK(got.size() == 1 && errs[0] == 0 && got[0] == payload);
        uint8_t seq = static_cast<uint8_t>(f["seq"].as_int());
        if (f["direction"].str == "to_host") {
            CHECK(pack_from(name, seq, f["message"]) == payload);
        } else {
            Device dev;
            dev.feed(wire);
            if (dev.board.tx != hex(f["response"])) {
                printf("  sent     %s\n  expected %s\n", to_hex(dev.board.tx).c_str(),
                       f["response"].str.c_str());
            }
            CHECK(dev.board.tx == hex(f["response"]));
        }
        end();
    }

    for (const Json &m : v["malformed"].arr) {
        begin("malformed " + m["name"].str);
        std::vector<uint8_t> wire = hex(m["wire"]);
        std::vector<int> errs;
        decode_all(wire, &errs);
        if (!m["frame_error"].is_null()) {
            CHECK(!errs.empty() && std::string(frame_error_name(errs[0])) == m["frame_error"].str);
        }
        Device dev;
        dev.feed(wire);
        std::vector<uint8_t> want = m["response"].is_null() ? std::vector<uint8_t>() : hex(m["response"]);
        if (dev.board.tx != want) {
            printf("  sent     %s\n  expected %s\n", to_hex(dev.board.tx).c_str(), to_hex(want).c_str());
        }
        CHECK(dev.board.tx == want);
        // Counted: a frame error in its counter, an intact refused frame as rejected.
        const Stats &s = dev.app.stats;
        uint32_t bad = s.rx_crc + s.rx_cobs + s.rx_too_short + s.rx_oversize + s.rx_rejected;
        CHECK(m["response"].is_null() ? bad == 0 : bad >= 1);
        end();
    }
}

std::vector<uint8_t> request(uint8_t type, uint8_t seq, const std::vector<uint8_t> &body) {
    std::vector<uint8_t> p = {kProtocolVersion, type, seq};
    p.insert(p.end(), body.begin(), body.end());
    uint8_t out[kMaxWire];
    size_t n = frame_encode(p.data(), p.size(), out, sizeof out);
    return std::vector<uint8_t>(out, out + n);
}

std::vector<uint8_t> duties_body(uint16_t a, uint16_t b, uint16_t c) {
    return {static_cast<uint8_t>(a), static_cast<uint8_t>(a >> 8), static_cast<uint8_t>(b),
            static_cast<uint8_t>(b >> 8), static_cast<uint8_t>(c), static_cast<uint8_t>(c >> 8)};
}

void advance_ms(Device &dev, uint32_t ms) {
    for (uint32_t i = 0; i < ms; ++i) {
        dev.board.micros += 1000;
        app_poll(dev.app);
    }
}

// The last telemetry frame the device sent.
bool last_telemetry(const Device &dev, Telemetry &t) {
    std::vector<std::vector<uint8_t>> frames = decode_all(dev.board.tx, nullptr);
    for (size_t i = frames.size(); i-- > 0;) {
        const std::vector<uint8_t> &p = frames[i];
        if (p.size() == 3 + kLenTelemetry && p[1] == kMsgTelemetry) {
            const uint8_t *b = p.data() + 3;
            t.timestamp_us = get_u32(b);
            for (int k = 0; k < 3; ++k) {
                t.raw_counts[k] = static_cast<int32_t>(get_u32(b + 4 + 4 * k));
                t.tension_un[k] = static_cast<int32_t>(get_u32(b + 16 + 4 * k));
                t.duty[k] = get_u16(b + 28 + 2 * k);
            }
            t.flags = get_u16(b + 34);
            t.channel_faults = b[36];
            return true;
        }
    }
    return false;
}

void test_safety() {
    begin("watchdog_cuts_pwm_after_silence");
    {
        Device dev;
        dev.feed(request(kMsgSetDuties, 1, duties_body(3000, 4000, 5000)));
        CHECK(dev.board.pwm[0] == 3000 && dev.board.pwm[2] == 5000);
        advance_ms(dev, 250);
        CHECK(dev.board.pwm[1] == 4000);  // not yet
        CHECK(!dev.app.safety.watchdog_tripped);
        advance_ms(dev, 2);
        CHECK(dev.board.pwm[0] == 0 && dev.board.pwm[1] == 0 && dev.board.pwm[2] == 0);
        CHECK(dev.app.safety.watchdog_tripped);
        advance_ms(dev, 25);
        Telemetry t;
        CHECK(last_telemetry(dev, t) && (t.flags & kStatusWatchdogTripped));
    }
    end();

    begin("heartbeats_keep_outputs_on_and_do_not_rearm_a_trip");
    {
        Device dev;
        dev.feed(request(kMsgSetDuties, 1, duties_body(3000, 0, 0)));
        for (int i = 0; i < 10; ++i) {
            advance_ms(dev, 200);
            dev.feed(request(kMsgHeartbeat, 2, {}));
        }
        CHECK(dev.board.pwm[0] == 3000);
        advance_ms(dev, 300);
        CHECK(dev.board.pwm[0] == 0);
        dev.feed(request(kMsgHeartbeat, 3, {}));
        advance_ms(dev, 1);
        CHECK(dev.board.pwm[0] == 0);
        CHECK(dev.app.safety.watchdog_tripped);
        dev.feed(request(kMsgSetDuties, 4, duties_body(1000, 0, 0)));
        CHECK(dev.board.pwm[0] == 1000 && !dev.app.safety.watchdog_tripped);
    }
    end();

    begin("configured_watchdog_time_is_used");
    {
        Device dev;
        // watchdog 100 ms, cap 10000, heat 600 s, threshold 10000
        dev.feed(request(kMsgSetConfig, 1, {100, 0, 0x10, 0x27, 0xC0, 0x27, 0x09, 0x00, 0x10, 0x27}));
        dev.feed(request(kMsgSetDuties, 2, duties_body(2000, 0, 0)));
        advance_ms(dev, 99);
        CHECK(dev.board.pwm[0] == 2000);
        advance_ms(dev, 3);
        CHECK(dev.board.pwm[0] == 0);
    }
    end();

    begin("duty_cap_limits_and_flags");
    {
        Device dev;
        dev.feed(request(kMsgSetDuties, 1, duties_body(10000, 9500, 100)));
        CHECK(dev.board.pwm[0] == kDefaultDutyCap && dev.board.pwm[1] == kDefaultDutyCap);
        CHECK(dev.board.pwm[2] == 100);
        CHECK(safety_flags(dev.app.safety) & kStatusDutyCapped);
    }
    end();

    begin("heat_limit_switches_a_spring_off_until_rearmed");
    {
        Safety s;
        safety_init(s, 0);
        s.cfg.max_heat_ms = 1000;
        s.cfg.watchdog_ms = 5000;
        uint16_t d[3] = {6000, 4000, 0};
        safety_set_duties(s, d, 0);
        for (uint32_t t = 0; t <= 999; ++t) {
            safety_update(s, t);
        }
        CHECK(s.applied[0] == 6000);
        safety_update(s, 1000);
        CHECK(s.applied[0] == 0 && s.applied[1] == 4000);
        CHECK(safety_flags(s) & kStatusHeatLimit);
        CHECK(safety_heat_mask(s) == 0x10);
        safety_set_duties(s, d, 1001);  // the same high duty does not re-arm it
        safety_update(s, 1002);
        CHECK(s.applied[0] == 0);
        uint16_t low[3] = {3000, 4000, 0};
        safety_set_duties(s, low, 1003);
        safety_update(s, 1004);
        CHECK(s.applied[0] == 3000 && !(safety_flags(s) & kStatusHeatLimit));
    }
    end();

    begin("pump_follows_the_watchdog");
    {
        Device dev;
        dev.feed(request(kMsgHeartbeat, 1, {}));
        dev.feed(request(kMsgSetPump, 2, {1}));
        CHECK(dev.board.pump);
        advance_ms(dev, 300);
        CHECK(!dev.board.pump);
    }
    end();
}

void test_calibration_and_telemetry() {
    begin("calibration_image_round_trips_and_rejects_corruption");
    {
        Calibration c[3] = {{100, 2.5f}, {-5, 0.25f}, {7, 1e3f}};
        uint8_t img[kCalImageLen];
        calibration_image(c, 5, img);
        Calibration back[3];
        uint8_t mask = 0;
        CHECK(calibration_parse(img, back, &mask) && mask == 5);
        CHECK(back[1].offset_counts == -5 && back[2].scale_un_per_count == 1e3f);
        for (uint8_t i = 0; i < kCalImageLen; ++i) {
            uint8_t bad[kCalImageLen];
            memcpy(bad, img, sizeof bad);
            bad[i] ^= 0x04;
            Calibration x[3];
            uint8_t mx = 0;
            CHECK(!calibration_parse(bad, x, &mx));
        }
    }
    end();

    begin("calibration_survives_a_reset");
    {
        Device dev;
        std::vector<uint8_t> body = {2, 0x10, 0x27, 0, 0};  // channel 2, offset 10000
        float scale = 4.5f;
        uint8_t sb[4];
        put_f32(sb, scale);
        body.insert(body.end(), sb, sb + 4);
        dev.feed(request(kMsgSetCalibration, 1, body));
        CHECK(dev.board.eeprom_writes > 0);
        CHECK(!dev.board.tx.empty());  // the ACK, after the write
        dev.reset();
        CHECK(dev.app.cal[2].offset_counts == 10000 && dev.app.cal[2].scale_un_per_count == 4.5f);
        CHECK(dev.app.cal_source[2] == 1 && dev.app.cal_source[0] == 0);
        dev.board.hx_value[2] = 12000;
        dev.board.hx_ready[2] = true;
        advance_ms(dev, 21);
        Telemetry t;
        CHECK(last_telemetry(dev, t) && t.tension_un[2] == 9000);
        // A corrupted EEPROM falls back to the defaults.
        dev.board.eeprom[5] ^= 0xFF;
        dev.reset();
        CHECK(dev.app.cal[2].offset_counts == 0 && dev.app.cal_source[2] == 0);
    }
    end();

    begin("tare_uses_the_recent_readings");
    {
        Device dev;
        for (int k = 0; k < 4; ++k) {
            for (int c = 0; c < 3; ++c) {
                dev.board.hx_value[c] = 1000 * (c + 1) + k;
                dev.board.hx_ready[c] = true;
            }
            advance_ms(dev, 13);
        }
        dev.board.tx.clear();
        dev.feed(request(kMsgTare, 1, {0b101}));
        CHECK(dev.app.cal[0].offset_counts == 1001);  // mean of 1000..1003, truncated
        CHECK(dev.app.cal[1].offset_counts == 0);
        CHECK(dev.app.cal[2].offset_counts == 3001);
        CHECK(dev.app.cal_source[0] == 2);
    }
    end();

    begin("telemetry_runs_at_50_hz");
    {
        Device dev;
        advance_ms(dev, 1000);
        std::vector<std::vector<uint8_t>> frames = decode_all(dev.board.tx, nullptr);
        int n = 0;
        for (const std::vector<uint8_t> &p : frames) {
            n += (p.size() > 2 && p[1] == kMsgTelemetry) ? 1 : 0;
        }
        CHECK(n == 50);
    }
    end();

    begin("missing_readings_are_a_sensor_fault");
    {
        Device dev;
        dev.board.hx_ready[0] = dev.board.hx_ready[1] = dev.board.hx_ready[2] = true;
        advance_ms(dev, 10);
        dev.board.hx_ready[0] = dev.board.hx_ready[2] = true;  // channel 1 stalls
        advance_ms(dev, 150);
        Telemetry t;
        CHECK(last_telemetry(dev, t) && !(t.flags & kStatusSensorFault));
        advance_ms(dev, 100);
        CHECK(last_telemetry(dev, t) && (t.flags & kStatusSensorFault));
        CHECK((t.channel_faults & 0x07) != 0);
    }
    end();

    begin("a_full_transmit_queue_drops_telemetry_and_flags_overrun");
    {
        Device dev;
        dev.board.tx_draining = false;
        advance_ms(dev, 200);
        CHECK(dev.app.stats.tx_dropped > 0);
        CHECK(dev.app.overrun);
        // Replies still get through once there is room again.
        dev.board.tx_draining = true;
        dev.board.tx_pending = 0;
        advance_ms(dev, 25);
        Telemetry t;
        CHECK(last_telemetry(dev, t) && (t.flags & kStatusOverrun));
        advance_ms(dev, 20);
        CHECK(last_telemetry(dev, t) && !(t.flags & kStatusOverrun));
    }
    end();

    begin("a_missed_period_is_an_overrun_not_a_burst");
    {
        Device dev;
        advance_ms(dev, 30);
        size_t before = decode_all(dev.board.tx, nullptr).size();
        dev.board.micros += 100000;  // the loop stalls for 100 ms
        app_poll(dev.app);
        size_t after = decode_all(dev.board.tx, nullptr).size();
        CHECK(after == before + 1);
        Telemetry t;
        CHECK(last_telemetry(dev, t) && (t.flags & kStatusOverrun));
    }
    end();

    begin("reboot_waits_for_the_ack_to_leave");
    {
        Device dev;
        dev.feed(request(kMsgReboot, 1, {}));
        CHECK(dev.board.rebooted);
        std::vector<std::vector<uint8_t>> frames = decode_all(dev.board.tx, nullptr);
        CHECK(!frames.empty() && frames[0].size() == 4 && frames[0][1] == kMsgAck);
    }
    end();
}


// Answers of one type in the bytes sent so far, with their sequence numbers in order.
std::vector<uint8_t> answers_of(const Device &dev, uint8_t type) {
    std::vector<uint8_t> seqs;
    for (const std::vector<uint8_t> &p : decode_all(dev.board.tx, nullptr)) {
        if (p.size() >= 3 && p[1] == type) {
            seqs.push_back(p[2]);
        }
    }
    return seqs;
}

std::vector<uint8_t> calibration_body(uint8_t ch, int32_t offset, float scale) {
    std::vector<uint8_t> b(9);
    b[0] = ch;
    put_u32(b.data() + 1, static_cast<uint32_t>(offset));
    put_f32(b.data() + 5, scale);
    return b;
}

void test_issue14_fixes() {
    begin("a_tare_never_reaches_eeprom_through_set_calibration");
    {
        Device dev;
        for (int k = 0; k < 4; ++k) {
            for (int c = 0; c < 3; ++c) {
                dev.board.hx_value[c] = 5000 * (c + 1);
                dev.board.hx_ready[c] = true;
            }
            advance_ms(dev, 13);
        }
        dev.feed(request(kMsgTare, 1, {0b001}));
        CHECK(dev.app.cal[0].offset_counts == 5000 && dev.app.cal_source[0] == 2);
        dev.feed(request(kMsgSetCalibration, 2, calibration_body(1, -300, 2.0f)));
        CHECK(answers_of(dev, kMsgAck).size() == 2);
        // RAM: channel 0 keeps its tare until the reset.
        CHECK(dev.app.cal[0].offset_counts == 5000 && dev.app.cal_source[0] == 2);
        dev.reset();
        CHECK(dev.app.cal[0].offset_counts == 0 && dev.app.cal_source[0] == 0);
        CHECK(dev.app.cal[1].offset_counts == -300 && dev.app.cal_source[1] == 1);
        CHECK(dev.app.cal_stored_mask == 0b010);
    }
    end();

    begin("pump_after_a_watchdog_trip_waits_for_set_pump_and_set_duties");
    {
        Device dev;
        dev.feed(request(kMsgSetDuties, 1, duties_body(2000, 0, 0)));
        dev.feed(request(kMsgSetPump, 2, {1}));
        CHECK(dev.board.pump);
        advance_ms(dev, 300);
        CHECK(!dev.board.pump && dev.board.pwm[0] == 0 && dev.app.safety.watchdog_tripped);
        // New duties alone bring the springs back, not the pump (the trip forgot it).
        dev.feed(request(kMsgSetDuties, 3, duties_body(1000, 0, 0)));
        CHECK(dev.board.pwm[0] == 1000 && !dev.board.pump);
        advance_ms(dev, 300);
        CHECK(dev.app.safety.watchdog_tripped);
        // A SET_PUMP during the trip is acknowledged and takes effect with the next SET_DUTIES.
        dev.board.tx.clear();
        dev.feed(request(kMsgSetPump, 4, {1}));
        CHECK(answers_of(dev, kMsgAck) == std::vector<uint8_t>({4}));
        advance_ms(dev, 5);
        CHECK(!dev.board.pump);
        dev.feed(request(kMsgSetDuties, 5, duties_body(1000, 0, 0)));
        CHECK(dev.board.pump && dev.board.pwm[0] == 1000);
    }
    end();

    begin("thirty_hellos_back_to_back_get_thirty_answers_in_order");
    {
        Device dev;
        dev.board.tx_draining = false;  // the line is busy: replies must wait in the queue
        std::vector<uint8_t> burst;
        for (uint8_t k = 1; k <= 30; ++k) {
            std::vector<uint8_t> f = request(kMsgHello, k, {});
            burst.insert(burst.end(), f.begin(), f.end());
        }
        dev.feed(burst);
        CHECK(answers_of(dev, kMsgHelloReply).size() < 30);  // not all fitted at once
        for (int i = 0; i < 100; ++i) {  // the UART drains
            dev.board.tx_pending = 0;
            app_poll(dev.app);
        }
        std::vector<uint8_t> seqs = answers_of(dev, kMsgHelloReply);
        CHECK(seqs.size() == 30);
        for (size_t i = 0; i < seqs.size(); ++i) {
            CHECK(seqs[i] == i + 1);
        }
    }
    end();

    begin("answers_beyond_the_queue_are_counted_in_tx_dropped");
    {
        Device dev;
        dev.board.tx_draining = false;
        dev.board.tx_capacity = 0;  // nothing leaves
        for (uint8_t k = 1; k <= 40; ++k) {
            dev.feed(request(kMsgHeartbeat, k, {}));
        }
        CHECK(dev.app.reply_len == kReplyQueueLen);
        CHECK(dev.app.stats.tx_dropped >= 40 - kReplyQueueLen);
        dev.board.tx_capacity = 127;
        for (int i = 0; i < 100; ++i) {
            dev.board.tx_pending = 0;
            app_poll(dev.app);
        }
        CHECK(answers_of(dev, kMsgAck).size() == kReplyQueueLen);
    }
    end();

    begin("the_watchdog_waits_for_the_first_command");
    {
        Device dev;
        advance_ms(dev, 1000);
        CHECK(!dev.app.safety.watchdog_tripped);
        Telemetry t;
        CHECK(last_telemetry(dev, t) && !(t.flags & kStatusWatchdogTripped));
        dev.feed(request(kMsgSetPump, 1, {1}));  // the first command arms it
        CHECK(dev.board.pump);
        advance_ms(dev, 250);
        CHECK(dev.board.pump && !dev.app.safety.watchdog_tripped);
        advance_ms(dev, 2);
        CHECK(!dev.board.pump && dev.app.safety.watchdog_tripped);
    }
    end();
}

}  // namespace

std::vector<uint8_t> fan_body(uint16_t duty) {
    return {static_cast<uint8_t>(duty), static_cast<uint8_t>(duty >> 8)};
}

// Time the fan pin spends on over `ms` milliseconds, sampled every 100 us.
uint32_t fan_on_us(Device &dev, uint32_t ms) {
    uint32_t on = 0;
    for (uint32_t i = 0; i < ms * 10; ++i) {
        dev.board.micros += 100;
        app_poll(dev.app);
        if (dev.board.fan) {
            on += 100;
        }
    }
    return on;
}

void test_fan() {
    begin("hello_reports_the_fan");
    {
        Device dev;
        dev.feed(request(kMsgHello, 1, {}));
        std::vector<std::vector<uint8_t>> f = decode_all(dev.board.tx, nullptr);
        CHECK(f.size() == 1 && f[0].size() == 3 + kLenHelloReply && f[0][3 + 13] == kFeatureFan);
    }
    end();

    begin("set_fan_drives_a_50_hz_software_pwm_and_the_fan_on_flag");
    {
        Device dev;
        CHECK(!dev.board.fan);
        dev.feed(request(kMsgSetDuties, 1, duties_body(0, 0, 0)));
        dev.feed(request(kMsgSetFan, 2, fan_body(2500)));
        CHECK(answers_of(dev, kMsgAck) == std::vector<uint8_t>({1, 2}));
        // Heartbeats every 100 ms keep the watchdog fed over the 200 ms measured.
        dev.feed(request(kMsgHeartbeat, 3, {}));
        uint32_t on = fan_on_us(dev, 100);
        dev.feed(request(kMsgHeartbeat, 4, {}));
        on += fan_on_us(dev, 100);
        CHECK(on >= 49000 && on <= 51000);  // 25 % of 200 ms, within one sample per period
        CHECK(dev.board.fan_edges >= 19);     // ten periods: on and off in each
        Telemetry t;
        CHECK(last_telemetry(dev, t) && (t.flags & kStatusFanOn));
        dev.feed(request(kMsgSetFan, 5, fan_body(10000)));
        dev.feed(request(kMsgHeartbeat, 6, {}));
        CHECK(fan_on_us(dev, 100) == 100000);
        dev.feed(request(kMsgSetFan, 7, fan_body(0)));
        dev.feed(request(kMsgHeartbeat, 8, {}));
        CHECK(fan_on_us(dev, 100) == 0);
        CHECK(last_telemetry(dev, t) && !(t.flags & kStatusFanOn));
    }
    end();

    begin("set_fan_out_of_range_or_of_the_wrong_length_is_refused");
    {
        Device dev;
        dev.feed(request(kMsgSetFan, 1, fan_body(10001)));
        dev.feed(request(kMsgSetFan, 2, {1}));
        std::vector<std::vector<uint8_t>> f = decode_all(dev.board.tx, nullptr);
        CHECK(f.size() == 2 && f[0][1] == kMsgNack && f[0][4] == kNackOutOfRange);
        CHECK(f.size() == 2 && f[1][1] == kMsgNack && f[1][4] == kNackBadLength);
        CHECK(!dev.app.safety.watchdog_armed && dev.app.safety.fan_requested == 0);
    }
    end();

    begin("without_a_fan_fitted_hello_says_so_and_set_fan_takes_only_0");
    {
        Device dev;
        dev.app.fan_fitted = kFanFitted;  // the default build
        CHECK(!kFanFitted);
        dev.feed(request(kMsgHello, 1, {}));
        dev.feed(request(kMsgSetFan, 2, fan_body(1)));
        dev.feed(request(kMsgSetFan, 3, fan_body(0)));
        std::vector<std::vector<uint8_t>> f = decode_all(dev.board.tx, nullptr);
        CHECK(f.size() == 3 && f[0][3 + 13] == 0);
        CHECK(f.size() == 3 && f[1][1] == kMsgNack && f[1][4] == kNackOutOfRange);
        CHECK(f.size() == 3 && f[2][1] == kMsgAck && !dev.board.fan);
    }
    end();

    begin("fan_off_at_a_watchdog_trip_and_back_only_with_set_fan");
    {
        Device dev;
        dev.feed(request(kMsgSetDuties, 1, duties_body(2000, 0, 0)));
        dev.feed(request(kMsgSetFan, 2, fan_body(10000)));
        CHECK(dev.board.fan);
        advance_ms(dev, 300);  // the host went silent: everything off
        CHECK(!dev.board.fan && dev.board.pwm[0] == 0 && dev.app.safety.watchdog_tripped);
        dev.feed(request(kMsgSetDuties, 3, duties_body(1000, 0, 0)));
        dev.feed(request(kMsgHeartbeat, 4, {}));
        CHECK(fan_on_us(dev, 50) == 0);  // new duties alone do not bring the fan back
        dev.feed(request(kMsgSetFan, 5, fan_body(10000)));
        CHECK(dev.board.fan);
    }
    end();
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s protocol-vectors.json\n", argv[0]);
        return 2;
    }
    std::ifstream in(argv[1]);
    if (!in) {
        fprintf(stderr, "cannot read %s\n", argv[1]);
        return 2;
    }
    std::stringstream ss;
    ss << in.rdbuf();
    std::string err;
    Json v = json_parse(ss.str(), err);
    if (!err.empty()) {
        fprintf(stderr, "%s: %s\n", argv[1], err.c_str());
        return 2;
    }
    test_vectors(v);
    test_safety();
    test_calibration_and_telemetry();
    test_issue14_fixes();
    test_fan();
    printf("%d passed, %d failed\n", g_passed, g_failed);
    return g_failed == 0 ? 0 : 1;
}
