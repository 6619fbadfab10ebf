// The fake board of the host tests: a settable clock, captured UART bytes, an EEPROM array,
// settable HX711 readings.
#ifndef SMAROD_BOARD_FAKE_H
#define SMAROD_BOARD_FAKE_H

#include <stddef.h>
#include <stdint.h>

#include <deque>
#include <vector>

struct FakeBoard {
    uint32_t micros = 0;
    std::deque<uint8_t> rx;
    std::vector<uint8_t> tx;
    size_t tx_capacity = 127;  // like the AVR's ring buffer
    bool tx_draining = true;   // false: bytes stay queued (a stalled line)
    uint8_t eeprom[1024];
    bool hx_ready[3] = {false, false, false};
    int32_t hx_value[3] = {0, 0, 0};
    uint16_t pwm[3] = {0, 0, 0};
    bool pump = false;
    bool fan = false;       // the fan pin's level
    unsigned fan_edges = 0; // its changes (the software PWM)
    bool rebooted = false;
    uint8_t reset_cause = 1;
    unsigned eeprom_writes = 0;

    FakeBoard();
    // Queued bytes not yet "sent" (when tx_draining is false).
    size_t tx_pending = 0;
};

extern FakeBoard *g_board;

#endif
