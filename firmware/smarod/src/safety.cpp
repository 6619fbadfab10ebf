#include "safety.h"

namespace smarod {

Config default_config() {
    Config c;
    c.watchdog_ms = kDefaultWatchdogMs;
    c.duty_cap = kDefaultDutyCap;
    c.max_heat_ms = kDefaultMaxHeatMs;
    c.heat_threshold = kDefaultHeatThreshold;
    return c;
}

bool config_valid(const Config &c) {
    return c.watchdog_ms >= kMinWatchdogMs && c.watchdog_ms <= kMaxWatchdogMs &&
           c.duty_cap <= kDutyFull && c.max_heat_ms >= kMinMaxHeatMs &&
           c.max_heat_ms <= kMaxMaxHeatMs && c.heat_threshold >= 1 &&
           c.heat_threshold <= kDutyFull;
}

void safety_init(Safety &s, uint32_t now_ms) {
    s.cfg = default_config();
    for (uint8_t i = 0; i < 3; ++i) {
        s.requested[i] = 0;
        s.applied[i] = 0;
        s.heating[i] = false;
        s.heat_latched[i] = false;
        s.heat_start_ms[i] = now_ms;
    }
    s.pump_requested = false;
    s.pump_applied = false;
    s.fan_requested = 0;
    s.fan_applied = 0;
    s.watchdog_armed = false;
    s.watchdog_tripped = false;
    s.capped = false;
    s.last_feed_ms = now_ms;
}

void safety_set_duties(Safety &s, const uint16_t duty[3], uint32_t now_ms) {
    for (uint8_t i = 0; i < 3; ++i) {
        s.requested[i] = duty[i];
        if (s.heat_latched[i] && duty[i] < s.cfg.heat_threshold) {
            s.heat_latched[i] = false;
        }
    }
    s.watchdog_armed = true;
    s.watchdog_tripped = false;
    s.last_feed_ms = now_ms;
}

void safety_feed(Safety &s, uint32_t now_ms) {
    s.watchdog_armed = true;
    s.last_feed_ms = now_ms;
}

void safety_set_pump(Safety &s, bool on, uint32_t now_ms) {
    if (!s.watchdog_armed) {
        s.watchdog_armed = true;
        s.last_feed_ms = now_ms;
    }
    s.pump_requested = on;
}

void safety_set_fan(Safety &s, uint16_t duty, uint32_t now_ms) {
    if (!s.watchdog_armed) {
        s.watchdog_armed = true;
        s.last_feed_ms = now_ms;
    }
    s.fan_requested = duty;
}

void safety_update(Safety &s, uint32_t now_ms) {
    if (s.watchdog_armed && !s.watchdog_tripped &&
        static_cast<uint32_t>(now_ms - s.last_feed_ms) > s.cfg.watchdog_ms) {
        // The host went silent: everything off and the requests forgotten; the springs stay
        // off until new duties arrive, the pump until a SET_PUMP 1 (with or after them).
        s.watchdog_tripped = true;
        s.pump_requested = false;
        s.fan_requested = 0;
        for (uint8_t i = 0; i < 3; ++i) {
            s.requested[i] = 0;
        }
    }
    s.capped = false;
    for (uint8_t i = 0; i < 3; ++i) {
        uint16_t d = s.requested[i];
        if (d > s.cfg.duty_cap) {
            d = s.cfg.duty_cap;
            s.capped = true;
        }
        if (s.watchdog_tripped || s.heat_latched[i]) {
            d = 0;
        }
        if (d >= s.cfg.heat_threshold) {
            if (!s.heating[i]) {
                s.heating[i] = true;
                s.heat_start_ms[i] = now_ms;
            } else if (static_cast<uint32_t>(now_ms - s.heat_start_ms[i]) >= s.cfg.max_heat_ms) {
                s.heat_latched[i] = true;
                s.heating[i] = false;
                d = 0;
            }
        } else {
            s.heating[i] = false;
        }
        s.applied[i] = d;
    }
    s.pump_applied = s.pump_requested && !s.watchdog_tripped;
    s.fan_applied = s.watchdog_tripped ? 0 : s.fan_requested;
}

uint16_t safety_flags(const Safety &s) {
    uint16_t f = 0;
    if (s.watchdog_tripped) {
        f |= kStatusWatchdogTripped;
    }
    if (s.heat_latched[0] || s.heat_latched[1] || s.heat_latched[2]) {
        f |= kStatusHeatLimit;
    }
    if (s.capped) {
        f |= kStatusDutyCapped;
    }
    if (s.pump_applied) {
        f |= kStatusPumpOn;
    }
    if (s.fan_applied > 0) {
        f |= kStatusFanOn;
    }
    return f;
}

uint8_t safety_heat_mask(const Safety &s) {
    uint8_t m = 0;
    for (uint8_t i = 0; i < 3; ++i) {
        if (s.heat_latched[i]) {
            m |= static_cast<uint8_t>(1u << (4 + i));
        }
    }
    return m;
}

}  // namespace smarod
