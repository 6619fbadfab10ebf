// What the application needs from the hardware. board_avr.cpp implements it for the
// ATmega328P (Arduino Uno); the host tests bring a fake.
//
// Uno pins: HX711 SCK on D2, D3, D4 (PD2..PD4), HX711 DOUT on D5, D6, D7 (PD5..PD7);
// spring PWM on D9 (OC1A), D10 (OC1B), D11 (OC2A); pump on A0 (PC0); fan on A1 (PC1), a
// software PWM the application times (every hardware PWM pin of the Uno is taken: D3, D5 and
// D6 carry HX711 lines, D9, D10 and D11 the springs). UART 115200 8N1.
#ifndef SMAROD_BOARD_H
#define SMAROD_BOARD_H

#include <stddef.h>
#include <stdint.h>

namespace smarod {

void board_init();
// Microseconds since start (wraps after 71 minutes).
uint32_t board_micros();
// Takes one received byte, if there is one. Never blocks.
bool board_uart_read(uint8_t *byte);
// Queues `len` bytes for sending, all or none. Never blocks; false if there is no room.
bool board_uart_write(const uint8_t *data, size_t len);
// Free room in the transmit queue.
size_t board_uart_tx_free();
bool board_uart_tx_idle();
// Bytes lost so far because the receive queue was full.
uint32_t board_uart_rx_overflow();
// True when HX711 `ch` has a conversion ready (DOUT low).
bool board_hx711_ready(uint8_t ch);
// Clocks out the 24-bit reading of `ch` (gain 128 for the next one), sign-extended.
int32_t board_hx711_read(uint8_t ch);
// Sets spring `ch`'s PWM duty, parts per 10 000.
void board_set_pwm(uint8_t ch, uint16_t duty);
void board_set_pump(bool on);
// Sets the fan pin's level (the application switches it for its software PWM).
void board_set_fan(bool on);
void board_watchdog_kick();
// Resets the MCU through the hardware watchdog. Does not return on the AVR.
void board_reboot();
// The reset cause captured at start (MCUSR: 1 power-on, 2 external, 4 brown-out, 8 watchdog).
uint8_t board_reset_cause();
uint8_t board_eeprom_read(uint16_t addr);
// True when no EEPROM write is in progress.
bool board_eeprom_ready();
// Starts writing one byte; returns at once (the write takes about 3.4 ms on the AVR).
void board_eeprom_write(uint16_t addr, uint8_t value);

}  // namespace smarod

#endif
