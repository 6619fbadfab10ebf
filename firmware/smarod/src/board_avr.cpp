// board.h for the ATmega328P at 16 MHz (Arduino Uno). Builds with plain avr-gcc (Makefile)
// and inside the Arduino IDE (ARDUINO defined: the core owns Timer0, we use its micros()).
#ifdef __AVR__

#include "board.h"

#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <util/atomic.h>

#ifdef ARDUINO
#include <Arduino.h>
#endif

#ifndef F_CPU
#define F_CPU 16000000UL
#endif
#include <util/delay.h>

namespace {

const uint8_t kSckMask[3] = {_BV(PD2), _BV(PD3), _BV(PD4)};
const uint8_t kDoutMask[3] = {_BV(PD5), _BV(PD6), _BV(PD7)};

// Ring buffers (power-of-two sizes, single producer / single consumer).
const uint8_t kRxSize = 64;
const uint8_t kTxSize = 128;
volatile uint8_t rx_buf[kRxSize];
volatile uint8_t rx_head, rx_tail;
volatile uint32_t rx_overflow;
volatile uint8_t tx_buf[kTxSize];
volatile uint8_t tx_head, tx_tail;

#ifndef ARDUINO
volatile uint32_t timer0_overflows;
#endif

}  // namespace

// The reset cause, saved before anything can clear it; the watchdog is switched off here
// because after a watchdog reset it stays on with its shortest timeout.
uint8_t smarod_mcusr __attribute__((section(".noinit")));
extern "C" void smarod_save_mcusr(void) __attribute__((naked, used, section(".init3")));
extern "C" void smarod_save_mcusr(void) {
    smarod_mcusr = MCUSR;
    MCUSR = 0;
    wdt_disable();
}

ISR(USART_RX_vect) {
    uint8_t b = UDR0;
    uint8_t next = static_cast<uint8_t>((rx_head + 1) & (kRxSize - 1));
    if (next == rx_tail) {
        ++rx_overflow;
        return;
    }
    rx_buf[rx_head] = b;
    rx_head = next;
}

ISR(USART_UDRE_vect) {
    if (tx_head == tx_tail) {
        UCSR0B &= static_cast<uint8_t>(~_BV(UDRIE0));
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = static_cast<uint8_t>((tx_tail + 1) & (kTxSize - 1));
}

#ifndef ARDUINO
ISR(TIMER0_OVF_vect) { ++timer0_overflows; }
#endif

namespace smarod {

void board_init() {
    // Outputs low before anything else.
    PORTB &= static_cast<uint8_t>(~(_BV(PB1) | _BV(PB2) | _BV(PB3)));
    DDRB |= _BV(PB1) | _BV(PB2) | _BV(PB3);
    PORTC &= static_cast<uint8_t>(~(_BV(PC0) | _BV(PC1)));
    DDRC |= _BV(PC0) | _BV(PC1);
    // HX711: SCK outputs low, DOUT inputs.
    PORTD &= static_cast<uint8_t>(~(kSckMask[0] | kSckMask[1] | kSckMask[2]));
    DDRD |= kSckMask[0] | kSckMask[1] | kSckMask[2];
    DDRD &= static_cast<uint8_t>(~(kDoutMask[0] | kDoutMask[1] | kDoutMask[2]));
    // A reset of this MCU does not reset the HX711s: one caught in the middle of a readout
    // would hand out the rest of that word as the next reading. Power-cycle them (SCK high
    // for over 60 us powers them down, low again resets them to channel A, gain 128; the
    // first conversion follows after their settling time).
    PORTD |= kSckMask[0] | kSckMask[1] | kSckMask[2];
    _delay_us(100);
    PORTD &= static_cast<uint8_t>(~(kSckMask[0] | kSckMask[1] | kSckMask[2]));

    // Timer1 and Timer2: fast 8-bit PWM, clk/64 -> 977 Hz, duty (OCR + 1) / 256. 0 % and 100 %
    // disconnect the compare unit and hold the pin (fast PWM cannot make a steady low).
    OCR1A = 0;
    OCR1B = 0;
    OCR2A = 0;
    TCCR1A = _BV(WGM10);
    TCCR1B = _BV(WGM12) | _BV(CS11) | _BV(CS10);
    TCCR2A = _BV(WGM21) | _BV(WGM20);
    TCCR2B = _BV(CS22);

#ifndef ARDUINO
    // Timer0: normal mode, clk/64 -> 4 us per tick, overflow every 1.024 ms.
    TCCR0A = 0;
    TCCR0B = _BV(CS01) | _BV(CS00);
    TIMSK0 = _BV(TOIE0);
#endif

    // UART 115200 8N1 (U2X, UBRR 16: 117647 baud, the Arduino default, 2.1 % off).
    UCSR0A = _BV(U2X0);
    UBRR0 = 16;
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);

    wdt_enable(WDTO_250MS);
    sei();
}

uint32_t board_micros() {
#ifdef ARDUINO
    return micros();
#else
    uint32_t m;
    uint8_t t;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        m = timer0_overflows;
        t = TCNT0;
        if ((TIFR0 & _BV(TOV0)) && t < 255) {
            ++m;
        }
    }
    return ((m << 8) + t) * 4;
#endif
}

bool board_uart_read(uint8_t *byte) {
    if (rx_head == rx_tail) {
        return false;
    }
    *byte = rx_buf[rx_tail];
    rx_tail = static_cast<uint8_t>((rx_tail + 1) & (kRxSize - 1));
    return true;
}

size_t board_uart_tx_free() {
    uint8_t used = static_cast<uint8_t>((tx_head - tx_tail) & (kTxSize - 1));
    return static_cast<size_t>(kTxSize - 1 - used);
}

bool board_uart_write(const uint8_t *data, size_t len) {
    if (board_uart_tx_free() < len) {
        return false;
    }
    for (size_t i = 0; i < len; ++i) {
        tx_buf[tx_head] = data[i];
        tx_head = static_cast<uint8_t>((tx_head + 1) & (kTxSize - 1));
    }
    UCSR0A = _BV(U2X0) | _BV(TXC0);  // writing 1 clears TXC0: "idle" waits for these bytes
    UCSR0B |= _BV(UDRIE0);
    return true;
}

bool board_uart_tx_idle() {
    return tx_head == tx_tail && (UCSR0A & _BV(TXC0)) != 0;
}

uint32_t board_uart_rx_overflow() {
    uint32_t v;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { v = rx_overflow; }
    return v;
}

bool board_hx711_ready(uint8_t ch) { return (PIND & kDoutMask[ch]) == 0; }

int32_t board_hx711_read(uint8_t ch) {
    const uint8_t sck = kSckMask[ch];
    const uint8_t dout = kDoutMask[ch];
    uint32_t v = 0;
    // 24 data bits MSB first, then one more pulse selects channel A, gain 128. Interrupts are
    // held off only for each high phase (it must stay under 60 us).
    for (uint8_t i = 0; i < 25; ++i) {
        cli();
        PORTD |= sck;
        _delay_us(1);
        uint8_t bit = (PIND & dout) ? 1 : 0;
        PORTD &= static_cast<uint8_t>(~sck);
        sei();
        if (i < 24) {
            v = (v << 1) | bit;
        }
        _delay_us(1);
    }
    if (v & 0x800000UL) {
        v |= 0xFF000000UL;
    }
    return static_cast<int32_t>(v);
}

// Per channel: 0 steady low, 1 PWM, 2 steady high (0xFF: not set yet).
uint8_t pwm_mode[3] = {0xFF, 0xFF, 0xFF};

void board_set_pwm(uint8_t ch, uint16_t duty) {
    // n / 256 of the period high, n in 0..256.
    uint16_t n = static_cast<uint16_t>((static_cast<uint32_t>(duty) * 256 + 5000) / 10000);
    volatile uint8_t *tccr = ch == 2 ? &TCCR2A : &TCCR1A;
    volatile uint8_t *ocr = ch == 0 ? &OCR1AL : (ch == 1 ? &OCR1BL : &OCR2A);
    const uint8_t com = ch == 0 ? _BV(COM1A1) : (ch == 1 ? _BV(COM1B1) : _BV(COM2A1));
    const uint8_t pin = ch == 0 ? _BV(PB1) : (ch == 1 ? _BV(PB2) : _BV(PB3));
    uint8_t mode = n == 0 ? 0 : (n >= 256 ? 2 : 1);
    // Registers are written only on a change (a port write every loop would also upset
    // simavr's model of the other compare pins).
    if (mode == 1) {
        uint8_t v = static_cast<uint8_t>(n - 1);
        if (*ocr != v) {
            *ocr = v;
        }
    }
    if (mode == pwm_mode[ch]) {
        return;
    }
    pwm_mode[ch] = mode;
    if (mode == 1) {
        PORTB &= static_cast<uint8_t>(~pin);
        *tccr = static_cast<uint8_t>(*tccr | com);
    } else {
        *tccr = static_cast<uint8_t>(*tccr & ~com);
        if (mode == 0) {
            PORTB &= static_cast<uint8_t>(~pin);
        } else {
            PORTB |= pin;
        }
    }
}

void board_set_pump(bool on) {
    // Written only on a change: the pin sits on port C, away from the PWM pins.
    bool is_on = (PORTC & _BV(PC0)) != 0;
    if (on && !is_on) {
        PORTC |= _BV(PC0);
    } else if (!on && is_on) {
        PORTC &= static_cast<uint8_t>(~_BV(PC0));
    }
}

void board_set_fan(bool on) {
    bool is_on = (PORTC & _BV(PC1)) != 0;
    if (on && !is_on) {
        PORTC |= _BV(PC1);
    } else if (!on && is_on) {
        PORTC &= static_cast<uint8_t>(~_BV(PC1));
    }
}

void board_watchdog_kick() { wdt_reset(); }

void board_reboot() {
    cli();
    wdt_enable(WDTO_15MS);
    for (;;) {
    }
}

uint8_t board_reset_cause() { return smarod_mcusr; }

uint8_t board_eeprom_read(uint16_t addr) {
    return eeprom_read_byte(reinterpret_cast<const uint8_t *>(addr));
}

bool board_eeprom_ready() { return (EECR & _BV(EEPE)) == 0; }

void board_eeprom_write(uint16_t addr, uint8_t value) {
    EEAR = addr;
    EEDR = value;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        EECR |= _BV(EEMPE);
        EECR |= _BV(EEPE);
    }
}

}  // namespace smarod

#endif  // __AVR__
