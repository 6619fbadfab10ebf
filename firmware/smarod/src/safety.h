// The firmware's own safety logic: command watchdog, duty cap, maximum continuous heating
// time per spring. Pure logic on a millisecond clock, so the host tests can drive it.
#ifndef SMAROD_SAFETY_H
#define SMAROD_SAFETY_H

#include <stdint.h>

#include "messages.h"

namespace smarod {

static const uint16_t kDefaultWatchdogMs = 250;
static const uint16_t kDefaultDutyCap = 9000;         // 90 %
static const uint32_t kDefaultMaxHeatMs = 20000;      // 20 s
static const uint16_t kDefaultHeatThreshold = 5000;   // heating time counts at >= 50 % duty

static const uint16_t kMinWatchdogMs = 50;
static const uint16_t kMaxWatchdogMs = 5000;
static const uint32_t kMinMaxHeatMs = 100;
static const uint32_t kMaxMaxHeatMs = 600000;

Config default_config();
// True when every field of `c` is inside its documented range.
bool config_valid(const Config &c);

struct Safety {
    Config cfg;
    uint16_t requested[3];
    uint16_t applied[3];
    bool pump_requested;
    bool pump_applied;
    uint16_t fan_requested;  // parts per 10 000
    uint16_t fan_applied;
    bool watchdog_armed;  // the command watchdog runs from the first output command on
    bool watchdog_tripped;
    bool capped;
    bool heating[3];
    bool heat_latched[3];
    uint32_t heat_start_ms[3];
    uint32_t last_feed_ms;
};

void safety_init(Safety &s, uint32_t now_ms);
// A duty command from the host (each duty already checked <= kDutyFull). Feeds the watchdog,
// clears a watchdog trip, and re-arms a heat-limited channel whose new duty is below the
// threshold.
void safety_set_duties(Safety &s, const uint16_t duty[3], uint32_t now_ms);
// A heartbeat: feeds the watchdog only (a tripped watchdog stays tripped until new duties).
void safety_feed(Safety &s, uint32_t now_ms);
// A pump command. It arms the watchdog (if nothing did yet) but does not feed it. During a
// trip it is remembered and takes effect when the next SET_DUTIES clears the trip.
void safety_set_pump(Safety &s, bool on, uint32_t now_ms);
// A fan command (duty already checked <= kDutyFull), treated as the pump is: it arms the
// watchdog but does not feed it, and a trip switches the fan off and forgets it (every output
// off: the fan only cools, but a host that is gone leaves nothing running).
void safety_set_fan(Safety &s, uint16_t duty, uint32_t now_ms);
// Recomputes the applied outputs at `now_ms`. Call every loop. The watchdog runs only once
// armed (first SET_DUTIES, HEARTBEAT, SET_PUMP or SET_FAN); a trip zeroes the duty, pump and fan
// requests
// once, at the moment it trips.
void safety_update(Safety &s, uint32_t now_ms);
// kStatusWatchdogTripped | kStatusHeatLimit | kStatusDutyCapped | kStatusPumpOn | kStatusFanOn
// as they stand.
uint16_t safety_flags(const Safety &s);
// Bits 4..6: channels held off by the heat limit.
uint8_t safety_heat_mask(const Safety &s);

}  // namespace smarod

#endif
