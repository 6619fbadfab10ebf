#include "board_fake.h"

#include <string.h>

#include "board.h"

FakeBoard *g_board = nullptr;

FakeBoard::FakeBoard() { memset(eeprom, 0xFF, sizeof eeprom); }

namespace smarod {

void board_init() {}
uint32_t board_micros() { return g_board->micros; }

bool board_uart_read(uint8_t *byte) {
    if (g_board->rx.empty()) {
        return false;
    }
    *byte = g_board->rx.front();
    g_board->rx.pop_front();
    return true;
}

size_t board_uart_tx_free() {
    return g_board->tx_draining ? g_board->tx_capacity
                                : g_board->tx_capacity - g_board->tx_pending;
}

bool board_uart_write(const uint8_t *data, size_t len) {
    if (board_uart_tx_free() < len) {
        return false;
    }
    g_board->tx.insert(g_board->tx.end(), data, data + len);
    if (!g_board->tx_draining) {
        g_board->tx_pending += len;
    }
    return true;
}

bool board_uart_tx_idle() { return g_board->tx_draining || g_board->tx_pending == 0; }
uint32_t board_uart_rx_overflow() { return 0; }

bool board_hx711_ready(uint8_t ch) { return g_board->hx_ready[ch]; }
int32_t board_hx711_read(uint8_t ch) {
    g_board->hx_ready[ch] = false;
    return g_board->hx_value[ch];
}

void board_set_pwm(uint8_t ch, uint16_t duty) { g_board->pwm[ch] = duty; }
void board_set_pump(bool on) { g_board->pump = on; }
void board_set_fan(bool on) {
    if (on != g_board->fan) {
        ++g_board->fan_edges;
    }
    g_board->fan = on;
}
void board_watchdog_kick() {}
void board_reboot() { g_board->rebooted = true; }
uint8_t board_reset_cause() { return g_board->reset_cause; }
uint8_t board_eeprom_read(uint16_t addr) { return g_board->eeprom[addr]; }
bool board_eeprom_ready() { return true; }
void board_eeprom_write(uint16_t addr, uint8_t value) {
    g_board->eeprom[addr] = value;
    ++g_board->eeprom_writes;
}

}  // namespace smarod
