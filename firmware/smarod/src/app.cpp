#include "app.h"

#include "board.h"

namespace smarod {

namespace {

size_t build_hello(const App &app, uint8_t *out, uint8_t seq) {
    HelloReply h;
    h.fw_major = kFirmwareMajor;
    h.fw_minor = kFirmwareMinor;
    h.fw_patch = kFirmwarePatch;
    h.protocol_version = kProtocolVersion;
    h.channels = kChannels;
    h.telemetry_hz = kTelemetryHz;
    h.watchdog_ms = app.safety.cfg.watchdog_ms;
    h.duty_cap = app.safety.cfg.duty_cap;
    h.reset_cause = board_reset_cause();
    h.calibration_stored = app.cal_stored_mask;
    h.features = app.fan_fitted ? kFeatureFan : 0;
    return pack_hello_reply(out, seq, h);
}

// The payload of a queued answer, built from the state as it is when it is sent.
size_t build_reply(App &app, const PendingReply &r, uint8_t *out) {
    switch (r.type) {
    case kMsgAck:
        return pack_ack(out, r.seq, r.a);
    case kMsgNack:
        return pack_nack(out, r.seq, r.a, r.b);
    case kMsgHelloReply:
        return build_hello(app, out, r.seq);
    case kMsgCalibration: {
        CalibrationReply c;
        c.channel = r.a;
        c.cal = app.cal[r.a];
        c.source = app.cal_source[r.a];
        return pack_calibration(out, r.seq, c);
    }
    default:
        app.stats.rx_overflow = board_uart_rx_overflow();
        return pack_stats(out, r.seq, app.stats);
    }
}

// Sends queued answers, oldest first, while the transmit queue has room for the next one.
void flush_replies(App &app) {
    while (app.reply_len > 0) {
        uint8_t p[kMaxPayload];
        size_t len = build_reply(app, app.replies[app.reply_head], p);
        uint8_t wire[kMaxWire];
        size_t n = frame_encode(p, len, wire, sizeof wire);
        if (n != 0) {
            if (board_uart_tx_free() < n || !board_uart_write(wire, n)) {
                return;  // the UART is busy: this answer waits for room
            }
        } else {
            ++app.stats.tx_dropped;
        }
        app.reply_head = static_cast<uint8_t>((app.reply_head + 1) & (kReplyQueueLen - 1));
        --app.reply_len;
    }
}

// Queues one answer (and sends what fits now). Only a full queue drops it, counted.
void queue_reply(App &app, uint8_t type, uint8_t seq, uint8_t a, uint8_t b) {
    if (app.reply_len >= kReplyQueueLen) {
        ++app.stats.tx_dropped;
        return;
    }
    PendingReply &r = app.replies[(app.reply_head + app.reply_len) & (kReplyQueueLen - 1)];
    r.type = type;
    r.seq = seq;
    r.a = a;
    r.b = b;
    ++app.reply_len;
    flush_replies(app);
}

void send_ack(App &app, uint8_t seq, uint8_t type) { queue_reply(app, kMsgAck, seq, type, 0); }

void send_nack(App &app, uint8_t seq, uint8_t type, uint8_t code) {
    queue_reply(app, kMsgNack, seq, type, code);
}

void reject(App &app, uint8_t seq, uint8_t type, uint8_t code) {
    ++app.stats.rx_rejected;
    send_nack(app, seq, type, code);
}

// Telemetry goes out only when no answer is waiting and room for one stays free; otherwise
// it is dropped, counted in tx_dropped, and the next frame carries OVERRUN.
bool send_telemetry_frame(App &app, const uint8_t *payload, size_t len) {
    uint8_t wire[kMaxWire];
    size_t n = frame_encode(payload, len, wire, sizeof wire);
    if (n == 0 || app.reply_len > 0 || board_uart_tx_free() < n + kReplyReserve ||
        !board_uart_write(wire, n)) {
        ++app.stats.tx_dropped;
        return false;
    }
    return true;
}

void start_eeprom_write(App &app, uint8_t ack_seq) {
    // The image holds what was stored or set, never an offset a TARE changed in RAM.
    calibration_image(app.stored_cal, app.cal_stored_mask, app.eeprom_image);
    app.eeprom_pos = 0;
    app.eeprom_ack_seq = ack_seq;
    app.eeprom_ack_pending = true;
}

bool eeprom_busy(const App &app) { return app.eeprom_ack_pending; }

void step_eeprom(App &app) {
    if (!app.eeprom_ack_pending || !board_eeprom_ready()) {
        return;
    }
    // Skip bytes that already hold the right value (saves EEPROM wear and time).
    while (app.eeprom_pos < kCalImageLen) {
        uint16_t addr = static_cast<uint16_t>(kCalEepromAddr + app.eeprom_pos);
        uint8_t v = app.eeprom_image[app.eeprom_pos];
        ++app.eeprom_pos;
        if (board_eeprom_read(addr) != v) {
            board_eeprom_write(addr, v);
            return;  // one write in flight at a time; the ACK waits for the last one
        }
    }
    app.eeprom_ack_pending = false;
    send_ack(app, app.eeprom_ack_seq, kMsgSetCalibration);
}

void handle_frame(App &app, const uint8_t *p, uint8_t len) {
    ++app.stats.rx_frames;
    uint8_t version = p[0];
    uint8_t type = p[1];
    uint8_t seq = p[2];
    const uint8_t *body = p + 3;
    uint8_t blen = static_cast<uint8_t>(len - 3);
    if (version != kProtocolVersion) {
        reject(app, seq, type, kNackBadVersion);
        return;
    }
    switch (type) {
    case kMsgHello:
        if (blen != 0) {
            break;
        }
        queue_reply(app, kMsgHelloReply, seq, 0, 0);
        return;
    case kMsgSetDuties: {
        if (blen != kLenSetDuties) {
            break;
        }
        uint16_t d[3];
        for (uint8_t i = 0; i < 3; ++i) {
            d[i] = get_u16(body + 2 * i);
            if (d[i] > kDutyFull) {
                reject(app, seq, type, kNackOutOfRange);
                return;
            }
        }
        safety_set_duties(app.safety, d, app.now_ms);
        safety_update(app.safety, app.now_ms);
        for (uint8_t i = 0; i < 3; ++i) {
            board_set_pwm(i, app.safety.applied[i]);
        }
        send_ack(app, seq, type);
        return;
    }
    case kMsgHeartbeat:
        if (blen != 0) {
            break;
        }
        safety_feed(app.safety, app.now_ms);
        send_ack(app, seq, type);
        return;
    case kMsgTare: {
        if (blen != kLenTare) {
            break;
        }
        uint8_t mask = body[0];
        if (mask == 0 || mask > 7) {
            reject(app, seq, type, kNackOutOfRange);
            return;
        }
        for (uint8_t i = 0; i < 3; ++i) {
            if ((mask & (1u << i)) && (app.history_len[i] == 0 || app.sensor_fault[i])) {
                reject(app, seq, type, kNackSensorFault);
                return;
            }
        }
        for (uint8_t i = 0; i < 3; ++i) {
            if (mask & (1u << i)) {
                int32_t sum = 0;
                for (uint8_t k = 0; k < app.history_len[i]; ++k) {
                    sum += app.history[i][k];  // 4 x 24-bit values cannot overflow 32 bits
                }
                app.cal[i].offset_counts = sum / app.history_len[i];
                app.cal_source[i] = 2;
            }
        }
        send_ack(app, seq, type);
        return;
    }
    case kMsgSetCalibration: {
        if (blen != kLenSetCalibration) {
            break;
        }
        uint8_t ch = body[0];
        float scale = get_f32(body + 5);
        if (ch >= kChannels || !calibration_scale_valid(scale)) {
            reject(app, seq, type, kNackOutOfRange);
            return;
        }
        if (eeprom_busy(app)) {
            reject(app, seq, type, kNackBusy);
            return;
        }
        app.stored_cal[ch].offset_counts = static_cast<int32_t>(get_u32(body + 1));
        app.stored_cal[ch].scale_un_per_count = scale;
        app.cal[ch] = app.stored_cal[ch];
        app.cal_source[ch] = 1;
        app.cal_stored_mask = static_cast<uint8_t>(app.cal_stored_mask | (1u << ch));
        start_eeprom_write(app, seq);  // the ACK goes out once the image is in EEPROM
        return;
    }
    case kMsgGetCalibration: {
        if (blen != kLenGetCalibration) {
            break;
        }
        uint8_t ch = body[0];
        if (ch >= kChannels) {
            reject(app, seq, type, kNackOutOfRange);
            return;
        }
        queue_reply(app, kMsgCalibration, seq, ch, 0);
        return;
    }
    case kMsgSetPump:
        if (blen != kLenSetPump) {
            break;
        }
        if (body[0] > 1) {
            reject(app, seq, type, kNackOutOfRange);
            return;
        }
        safety_set_pump(app.safety, body[0] == 1, app.now_ms);
        safety_update(app.safety, app.now_ms);
        board_set_pump(app.safety.pump_applied);
        send_ack(app, seq, type);
        return;
    case kMsgSetFan: {
        if (blen != kLenSetFan) {
            break;
        }
        uint16_t duty = get_u16(body);
        if (duty > kDutyFull || (!app.fan_fitted && duty > 0)) {
            reject(app, seq, type, kNackOutOfRange);
            return;
        }
        safety_set_fan(app.safety, duty, app.now_ms);
        safety_update(app.safety, app.now_ms);
        board_set_fan(fan_level(app.safety.fan_applied, board_micros()));
        send_ack(app, seq, type);
        return;
    }
    case kMsgSetConfig: {
        if (blen != kLenSetConfig) {
            break;
        }
        Config c;
        c.watchdog_ms = get_u16(body);
        c.duty_cap = get_u16(body + 2);
        c.max_heat_ms = get_u32(body + 4);
        c.heat_threshold = get_u16(body + 8);
        if (!config_valid(c)) {
            reject(app, seq, type, kNackOutOfRange);
            return;
        }
        app.safety.cfg = c;
        send_ack(app, seq, type);
        return;
    }
    case kMsgGetStats:
        if (blen != 0) {
            break;
        }
        queue_reply(app, kMsgStats, seq, 0, 0);
        return;
    case kMsgReboot:
        if (blen != 0) {
            break;
        }
        send_ack(app, seq, type);
        app.reboot_pending = true;
        return;
    default:
        reject(app, seq, type, kNackUnknownType);
        return;
    }
    // Every `break` above is a known type with a body of the wrong length.
    reject(app, seq, type, kNackBadLength);
}

void read_sensors(App &app) {
    for (uint8_t i = 0; i < 3; ++i) {
        if (board_hx711_ready(i)) {
            int32_t v = board_hx711_read(i);
            app.raw[i] = v;
            app.history[i][app.history_pos[i]] = v;
            app.history_pos[i] = static_cast<uint8_t>((app.history_pos[i] + 1) % kTareSamples);
            if (app.history_len[i] < kTareSamples) {
                ++app.history_len[i];
            }
            app.last_sample_ms[i] = app.now_ms;
        }
        // A stale channel or a saturated reading (HX711 clips at 0x7FFFFF / 0x800000).
        bool stale = static_cast<uint32_t>(app.now_ms - app.last_sample_ms[i]) > kSensorTimeoutMs;
        bool saturated = app.raw[i] == 0x7FFFFF || app.raw[i] == -0x800000;
        app.sensor_fault[i] = stale || saturated || app.history_len[i] == 0;
    }
}

int32_t tension_un(const App &app, uint8_t i) {
    float t = static_cast<float>(app.raw[i] - app.cal[i].offset_counts) * app.cal[i].scale_un_per_count;
    if (t > 2.0e9f) {
        return 2000000000L;
    }
    if (t < -2.0e9f) {
        return -2000000000L;
    }
    return static_cast<int32_t>(t < 0 ? t - 0.5f : t + 0.5f);
}

void send_telemetry(App &app, uint32_t now_us) {
    Telemetry t;
    t.timestamp_us = now_us;
    uint8_t faults = safety_heat_mask(app.safety);
    bool any_fault = false;
    bool any_default = false;
    for (uint8_t i = 0; i < 3; ++i) {
        t.raw_counts[i] = app.raw[i];
        t.tension_un[i] = tension_un(app, i);
        t.duty[i] = app.safety.applied[i];
        if (app.sensor_fault[i]) {
            faults = static_cast<uint8_t>(faults | (1u << i));
            any_fault = true;
        }
        if (app.cal_source[i] == 0) {
            any_default = true;
        }
    }
    uint16_t flags = safety_flags(app.safety);
    if (any_fault) {
        flags |= kStatusSensorFault;
    }
    if (any_default) {
        flags |= kStatusCalibrationDefault;
    }
    if (eeprom_busy(app)) {
        flags |= kStatusEepromBusy;
    }
    if (app.overrun) {
        flags |= kStatusOverrun;
    }
    t.flags = flags;
    t.channel_faults = faults;
    uint8_t p[kMaxPayload];
    if (send_telemetry_frame(app, p, pack_telemetry(p, app.telemetry_seq, t))) {
        app.overrun = false;  // reported once, then cleared
    } else {
        app.overrun = true;
    }
    ++app.telemetry_seq;
}

}  // namespace

void app_init(App &app) {
    app.decoder.reset();
    app.last_us = board_micros();
    app.us_rem = 0;
    app.now_ms = 0;
    safety_init(app.safety, 0);
    calibration_defaults(app.stored_cal);
    app.cal_stored_mask = 0;
    uint8_t image[kCalImageLen];
    for (uint8_t i = 0; i < kCalImageLen; ++i) {
        image[i] = board_eeprom_read(static_cast<uint16_t>(kCalEepromAddr + i));
    }
    uint8_t mask = 0;
    if (calibration_parse(image, app.stored_cal, &mask)) {
        app.cal_stored_mask = mask;
    }
    for (uint8_t i = 0; i < 3; ++i) {
        app.cal[i] = app.stored_cal[i];
        app.cal_source[i] = (app.cal_stored_mask & (1u << i)) ? 1 : 0;
        app.raw[i] = 0;
        app.history_len[i] = 0;
        app.history_pos[i] = 0;
        app.last_sample_ms[i] = 0;
        app.sensor_fault[i] = true;
        board_set_pwm(i, 0);
    }
    board_set_pump(false);
    board_set_fan(false);
    app.stats = Stats();
    app.next_telemetry_us = app.last_us + kTelemetryPeriodUs;
    app.telemetry_seq = 0;
    app.overrun = false;
    app.eeprom_pos = kCalImageLen;
    app.eeprom_ack_seq = 0;
    app.eeprom_ack_pending = false;
    app.reply_head = 0;
    app.reply_len = 0;
    app.reboot_pending = false;
    app.fan_fitted = kFanFitted;
}

bool fan_level(uint16_t duty, uint32_t now_us) {
    if (duty == 0) {
        return false;
    }
    if (duty >= kDutyFull) {
        return true;
    }
    uint32_t on_us = static_cast<uint32_t>(duty) * (kFanPeriodUs / kDutyFull);
    return now_us % kFanPeriodUs < on_us;
}

void app_feed_byte(App &app, uint8_t byte) {
    FrameDecoder::Status st = app.decoder.feed(byte);
    if (st == FrameDecoder::kFrame) {
        handle_frame(app, app.decoder.payload(), app.decoder.payload_len());
    } else if (st == FrameDecoder::kError) {
        FrameError e = app.decoder.error();
        switch (e) {
        case kFrameCrc: ++app.stats.rx_crc; break;
        case kFrameCobs: ++app.stats.rx_cobs; break;
        case kFrameTooShort: ++app.stats.rx_too_short; break;
        default: ++app.stats.rx_oversize; break;
        }
        send_nack(app, 0, 0, static_cast<uint8_t>(e));
    }
}

void app_poll(App &app) {
    board_watchdog_kick();
    uint32_t now_us = board_micros();
    uint32_t d = now_us - app.last_us;
    app.last_us = now_us;
    app.us_rem += d;
    app.now_ms += app.us_rem / 1000;
    app.us_rem %= 1000;

    // Bounded: at most one receive queue's worth per pass, so the loop never starves.
    uint8_t byte;
    for (uint8_t n = 0; n < 64 && board_uart_read(&byte); ++n) {
        app_feed_byte(app, byte);
    }

    flush_replies(app);

    read_sensors(app);
    safety_update(app.safety, app.now_ms);
    for (uint8_t i = 0; i < 3; ++i) {
        board_set_pwm(i, app.safety.applied[i]);
    }
    board_set_pump(app.safety.pump_applied);
    board_set_fan(fan_level(app.safety.fan_applied, now_us));
    step_eeprom(app);

    int32_t late = static_cast<int32_t>(now_us - app.next_telemetry_us);
    if (late >= 0) {
        if (late >= static_cast<int32_t>(kTelemetryPeriodUs)) {
            // A whole period was missed: say so and resynchronise instead of bursting.
            app.overrun = true;
            app.next_telemetry_us = now_us;
        }
        app.next_telemetry_us += kTelemetryPeriodUs;
        send_telemetry(app, now_us);
    }

    if (app.reboot_pending && app.reply_len == 0 && board_uart_tx_idle()) {
        board_reboot();
    }
}

}  // namespace smarod
