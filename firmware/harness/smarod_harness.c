/*
 * smarod-harness: runs the real smarod firmware ELF in simavr (ATmega328P, 16 MHz) in real
 * time, and gives a test what the Uno's board would:
 *   - the UART as a pseudo-terminal (its path is printed as "pty PATH" on stdout),
 *   - three emulated HX711s on the firmware's pins (SCK PD2..PD4, DOUT PD5..PD7), 80 Hz,
 *     delivering values the test sets (SCK high for over 60 us powers one down, as the
 *     chip does),
 *   - PWM duty measured on the spring pins (PB1, PB2, PB3), the pump pin (PC0) and the fan
 *     pin (PC1) from the pin levels themselves (time high / window),
 *   - reset of the MCU (EEPROM kept, as on the real chip).
 *
 * Control: one command per line on stdin, one answer line on stdout.
 *   hx CH COUNTS     HX711 CH (0..2) delivers COUNTS (24-bit signed) from its next conversion
 *   hxstall CH 0|1   HX711 CH stops (1) or resumes (0) converting: a sensor fault
 *   hxnoise CH RMS SEED  HX711 CH adds white noise of RMS counts (Gaussian, its own stream
 *                    from SEED) to each conversion, as the real converter's every reading has
 *                    its own noise; 0 (the start) delivers the set value exactly ("ok")
 *   pwm              "pwm D0 D1 D2 PUMP WINDOW_US FAN": duty of each spring pin, of the pump
 *                    pin and of the fan pin since the previous pwm command (or the start),
 *                    then a new window
 *   step C0 C1 C2    the twin's tick in one line: the three HX711s deliver C0 C1 C2 from
 *                    their next conversion, and the answer is the pwm window that ends now
 *                    and the simulated time: "step D0 D1 D2 PUMP WINDOW_US TIME_US FAN"
 *   reset            external reset of the MCU ("ok"); the HX711s keep their state, as on
 *                    the board (they have their own supply)
 *   reset-midread CH N  the same while the firmware was clocking HX711 CH out, N of its 24
 *                    bits read ("ok")
 *   time             "time US" of simulated time
 *   stats            "stats RX_BYTES TX_BYTES RESETS"
 *   hangup           closes the pseudo-terminal (the host sees the port go away) and opens
 *                    a new one under a new name: "pty NEWPATH"
 *   quit             stops
 * Usage: smarod-harness FIRMWARE.elf
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <pty.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_io.h>
#include <sim_irq.h>
#include <sim_cycle_timers.h>
#include <avr_ioport.h>
#include <avr_uart.h>

#define FREQ_HZ 16000000UL
#define HX_PERIOD_US 12500 /* 80 Hz conversions */
#define OUT_BUF 65536
#define IN_BUF 4096

static avr_t *avr;
static FILE *ctl; /* answers to the test; simavr's own chatter goes to stderr */
static int pty_master = -1;
static int pty_slave = -1;

/* UART -> pty */
static uint8_t out_buf[OUT_BUF];
static size_t out_len;
/* pty -> UART */
static uint8_t in_buf[IN_BUF];
static size_t in_head, in_len;
static int uart_xon = 1;
static unsigned long rx_bytes, tx_bytes, resets;

/* HX711 emulation */
typedef struct {
    int32_t value;   /* what the test set: delivered from the next conversion */
    int32_t latched; /* the conversion being read out: value + this conversion's noise */
    double noise_rms; /* counts */
    uint64_t rng;     /* xorshift64* state of this converter's noise */
    int stall;
    int bit;        /* rising edges seen in this readout */
    int ready;      /* DOUT low, waiting for SCK */
    int converting; /* a conversion timer is pending */
    int dout_level; /* what DOUT drives */
    avr_cycle_count_t sck_high_since;
    avr_irq_t *dout;
} hx711_t;
static hx711_t hx[3];

/* PWM measurement: pump PC0, springs PB1..PB3, fan PC1 */
typedef struct {
    int level;
    avr_cycle_count_t since;      /* last edge */
    avr_cycle_count_t high_cycles; /* in the current window */
} pin_meter_t;
static pin_meter_t meter[5];
static avr_cycle_count_t window_start;

static uint64_t wall_us(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000ULL + (uint64_t)ts.tv_nsec / 1000ULL;
}

static void uart_out_hook(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    if (out_len < OUT_BUF) {
        out_buf[out_len++] = (uint8_t)value;
    }
    tx_bytes++;
}

static void uart_xon_hook(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)value;
    (void)param;
    uart_xon = 1;
}

static void uart_xoff_hook(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)value;
    (void)param;
    uart_xon = 0;
}

/* Drives DOUT. simavr drops a raise that repeats the IRQ's last value, and an MCU reset
 * clears the pin behind the IRQ's back: `force` lowers it first so the pin follows (the MCU
 * does not run in between). */
static void hx_dout(hx711_t *h, int level, int force) {
    if (force) {
        avr_raise_irq(h->dout, level ? 0 : 1);
    }
    avr_raise_irq(h->dout, level);
    h->dout_level = level;
}

/* Uniform in (0, 1] from the converter's own xorshift64* stream. */
static double hx_uniform(hx711_t *h) {
    h->rng ^= h->rng >> 12;
    h->rng ^= h->rng << 25;
    h->rng ^= h->rng >> 27;
    uint64_t r = h->rng * 2685821657736338717ULL;
    return ((double)(r >> 11) + 1.0) / 9007199254740992.0;
}

/* One conversion's result: the set value plus its own noise (Box-Muller), within 24 bits. */
static int32_t hx_convert(hx711_t *h) {
    double v = (double)h->value;
    if (h->noise_rms > 0.0) {
        double u1 = hx_uniform(h), u2 = hx_uniform(h);
        v += h->noise_rms * sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
    }
    v = v < 0 ? v - 0.5 : v + 0.5;
    if (v > 8388607.0) {
        return 8388607;
    }
    if (v < -8388608.0) {
        return -8388608;
    }
    return (int32_t)v;
}

static avr_cycle_count_t hx_conversion_done(avr_t *a, avr_cycle_count_t when, void *param) {
    (void)a;
    (void)when;
    hx711_t *h = (hx711_t *)param;
    h->converting = 0;
    if (!h->stall) {
        h->latched = hx_convert(h);
        h->ready = 1;
        h->bit = 0;
        hx_dout(h, 0, 0); /* DOUT low: data ready */
    }
    return 0;
}

static void hx_start_conversion(hx711_t *h) {
    if (!h->converting) {
        h->converting = 1;
        avr_cycle_timer_register_usec(avr, HX_PERIOD_US, hx_conversion_done, h);
    }
}

/* SCK high for longer than this powers an HX711 down; SCK low again resets it. */
#define HX_POWER_DOWN_US 60

static void hx_power_up(hx711_t *h) {
    /* Reset: no readout in progress, DOUT high until the first conversion is done. */
    avr_cycle_timer_cancel(avr, hx_conversion_done, h);
    h->converting = 0;
    h->bit = 0;
    h->ready = 0;
    hx_dout(h, 1, 0);
    hx_start_conversion(h);
}

static void hx_sck_hook(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    hx711_t *h = (hx711_t *)param;
    if (!value) {
        /* Falling edge: after a long high phase the chip was powered down. */
        if (avr->cycle - h->sck_high_since > HX_POWER_DOWN_US * (FREQ_HZ / 1000000UL)) {
            hx_power_up(h);
        }
        return;
    }
    h->sck_high_since = avr->cycle; /* data changes on the rising edge */
    if (!h->ready) {
        return;
    }
    if (h->bit < 24) {
        uint32_t v = (uint32_t)h->latched & 0xFFFFFFu;
        hx_dout(h, (v >> (23 - h->bit)) & 1u, 0);
        h->bit++;
    } else {
        /* 25th pulse: gain 128 selected, DOUT high until the next conversion. */
        h->ready = 0;
        hx_dout(h, 1, 0);
        hx_start_conversion(h);
    }
}

static void pin_hook(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    pin_meter_t *m = (pin_meter_t *)param;
    int level = (value & 1u) ? 1 : 0;
    if (level == m->level) {
        return;
    }
    if (m->level) {
        m->high_cycles += avr->cycle - m->since;
    }
    m->level = level;
    m->since = avr->cycle;
}

static void meters_report(const char *prefix, int with_time) {
    avr_cycle_count_t now = avr->cycle;
    double window = (double)(now - window_start);
    double duty[5];
    for (int i = 0; i < 5; i++) {
        pin_meter_t *m = &meter[i];
        avr_cycle_count_t high = m->high_cycles + (m->level ? now - m->since : 0);
        duty[i] = window > 0 ? (double)high / window : 0.0;
        m->high_cycles = 0;
        m->since = now;
    }
    window_start = now;
    /* meter[0] is the pump (PC0), meter[1..3] the springs (PB1..PB3), meter[4] the fan (PC1),
     * last so that a reader of the older lines still finds every field where it was. */
    fprintf(ctl, "%s %.5f %.5f %.5f %.5f %.0f", prefix, duty[1], duty[2], duty[3], duty[0],
            window * 1e6 / FREQ_HZ);
    if (with_time) {
        fprintf(ctl, " %llu", (unsigned long long)(now / (FREQ_HZ / 1000000UL)));
    }
    fprintf(ctl, " %.5f\n", duty[4]);
}

static void hx_reset_all(void) {
    for (int i = 0; i < 3; i++) {
        hx[i].bit = 0;
        hx[i].ready = 0;
        hx[i].converting = 0;
        hx_dout(&hx[i], 1, 1);
        hx_start_conversion(&hx[i]);
    }
}

/* An MCU reset does not reach the HX711s (they have their own supply): each keeps its state,
 * a readout in progress included. The pins behind DOUT were cleared with the MCU: drive them
 * again; the pending conversions went with simavr's cycle timers: start them again. */
static void hx_after_mcu_reset(void) {
    for (int i = 0; i < 3; i++) {
        hx_dout(&hx[i], hx[i].dout_level, 1);
        if (hx[i].converting) {
            hx[i].converting = 0;
            hx_start_conversion(&hx[i]);
        }
    }
}

static void do_reset(void) {
    /* avr_reset clears the cycle timers; the EEPROM contents stay. */
    avr_reset(avr);
    /* The reset pin sets EXTRF in MCUSR (data address 0x54); simavr's reset does not. */
    avr->data[0x54] |= 0x02;
    resets++;
    in_len = 0;
    hx_after_mcu_reset();
}

static int open_pty(char *name) {
    if (openpty(&pty_master, &pty_slave, name, NULL, NULL) != 0) {
        perror("openpty");
        return -1;
    }
    struct termios t;
    tcgetattr(pty_slave, &t);
    cfmakeraw(&t);
    tcsetattr(pty_slave, TCSANOW, &t);
    fcntl(pty_master, F_SETFL, fcntl(pty_master, F_GETFL) | O_NONBLOCK);
    return 0;
}

static int handle_command(char *line) {
    int ch;
    long v;
    long c3[3];
    double rms;
    unsigned long long seed;
    if (sscanf(line, "step %ld %ld %ld", &c3[0], &c3[1], &c3[2]) == 3) {
        for (int i = 0; i < 3; i++) {
            hx[i].value = (int32_t)c3[i];
        }
        meters_report("step", 1);
    } else if (sscanf(line, "hx %d %ld", &ch, &v) == 2 && ch >= 0 && ch < 3) {
        hx[ch].value = (int32_t)v;
        fprintf(ctl, "ok\n");
    } else if (sscanf(line, "hxnoise %d %lf %llu", &ch, &rms, &seed) == 3 && ch >= 0 && ch < 3 &&
               rms >= 0.0 && rms < 1e6) {
        hx[ch].noise_rms = rms;
        /* xorshift needs a non-zero state; splitmix the seed so nearby seeds differ. */
        uint64_t z = (uint64_t)seed + 0x9E3779B97F4A7C15ULL * (uint64_t)(ch + 1);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
        hx[ch].rng = (z ^ (z >> 31)) | 1u;
        fprintf(ctl, "ok\n");
    } else if (sscanf(line, "hxstall %d %ld", &ch, &v) == 2 && ch >= 0 && ch < 3) {
        hx[ch].stall = v != 0;
        if (!hx[ch].stall) {
            hx_start_conversion(&hx[ch]);
        } else {
            hx[ch].ready = 0;
            hx_dout(&hx[ch], 1, 0);
        }
        fprintf(ctl, "ok\n");
    } else if (strncmp(line, "pwm", 3) == 0) {
        meters_report("pwm", 0);
    } else if (sscanf(line, "reset-midread %d %ld", &ch, &v) == 2 && ch >= 0 && ch < 3 && v >= 0 &&
               v < 24) {
        /* The MCU reset while it was clocking converter `ch` out: `v` bits were read. */
        hx711_t *h = &hx[ch];
        avr_cycle_timer_cancel(avr, hx_conversion_done, h);
        h->converting = 0;
        h->ready = 1;
        h->bit = (int)v;
        uint32_t word = (uint32_t)h->latched & 0xFFFFFFu;
        hx_dout(h, v == 0 ? 0 : (int)((word >> (24 - v)) & 1u), 0);
        do_reset();
        fprintf(ctl, "ok\n");
    } else if (strncmp(line, "reset", 5) == 0) {
        do_reset();
        fprintf(ctl, "ok\n");
    } else if (strncmp(line, "time", 4) == 0) {
        fprintf(ctl, "time %llu\n", (unsigned long long)(avr->cycle / (FREQ_HZ / 1000000UL)));
    } else if (strncmp(line, "stats", 5) == 0) {
        fprintf(ctl, "stats %lu %lu %lu\n", rx_bytes, tx_bytes, resets);
    } else if (strncmp(line, "hangup", 6) == 0) {
        char name[256];
        int old_master = pty_master, old_slave = pty_slave;
        in_len = 0;
        out_len = 0;
        /* The new pty is opened before the old one closes, so it gets a new name: a host
         * reopening the old path finds nothing, as with an unplugged board. */
        if (open_pty(name) != 0) {
            return 1;
        }
        close(old_master);
        close(old_slave);
        fprintf(ctl, "pty %s\n", name);
    } else if (strncmp(line, "quit", 4) == 0) {
        return 1;
    } else {
        fprintf(ctl, "error unknown command: %s\n", line);
    }
    fflush(ctl);
    return 0;
}

static int poll_stdin(void) {
    static char line[256];
    static size_t len;
    char buf[256];
    ssize_t n = read(STDIN_FILENO, buf, sizeof buf);
    if (n == 0) {
        return 1; /* the test went away */
    }
    if (n < 0) {
        return 0;
    }
    for (ssize_t i = 0; i < n; i++) {
        if (buf[i] == '\n') {
            line[len] = 0;
            len = 0;
            if (handle_command(line)) {
                return 1;
            }
        } else if (len + 1 < sizeof line) {
            line[len++] = buf[i];
        }
    }
    return 0;
}

static void poll_pty(avr_irq_t *uart_in) {
    if (in_len < IN_BUF) {
        uint8_t buf[256];
        size_t room = IN_BUF - in_len;
        ssize_t n = read(pty_master, buf, room < sizeof buf ? room : sizeof buf);
        for (ssize_t i = 0; i < n; i++) {
            in_buf[(in_head + in_len) % IN_BUF] = buf[i];
            in_len++;
        }
    }
    while (in_len > 0 && uart_xon) {
        uint8_t b = in_buf[in_head];
        in_head = (in_head + 1) % IN_BUF;
        in_len--;
        rx_bytes++;
        avr_raise_irq(uart_in, b);
    }
    if (out_len > 0) {
        ssize_t n = write(pty_master, out_buf, out_len);
        if (n > 0) {
            memmove(out_buf, out_buf + n, out_len - (size_t)n);
            out_len -= (size_t)n;
        } else if (n < 0 && errno != EAGAIN && errno != EINTR) {
            out_len = 0; /* nobody listening: drop, like a UART with no cable */
        }
    }
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s FIRMWARE.elf\n", argv[0]);
        return 2;
    }
    signal(SIGPIPE, SIG_IGN);
    ctl = fdopen(dup(STDOUT_FILENO), "w");
    if (!ctl) {
        perror("dup");
        return 1;
    }
    dup2(STDERR_FILENO, STDOUT_FILENO);
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(argv[1], &fw) != 0) {
        fprintf(stderr, "cannot read firmware %s\n", argv[1]);
        return 1;
    }
    avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) {
        fprintf(stderr, "simavr has no atmega328p\n");
        return 1;
    }
    avr_init(avr);
    avr->frequency = FREQ_HZ;
    avr->log = LOG_ERROR;
    avr_load_firmware(avr, &fw);

    /* The pty: raw, kept open on our side too so a host can close and reopen it. */
    char name[256];
    if (open_pty(name) != 0) {
        return 1;
    }
    fcntl(STDIN_FILENO, F_SETFL, fcntl(STDIN_FILENO, F_GETFL) | O_NONBLOCK);

    avr_irq_t *uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_out_hook, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            uart_xon_hook, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            uart_xoff_hook, NULL);
    /* Do not let simavr's own UART "stdio" echo get in the way. */
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~AVR_UART_FLAG_STDIO;
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);

    for (int i = 0; i < 3; i++) {
        hx[i].value = 0;
        hx[i].latched = 0;
        hx[i].noise_rms = 0.0;
        hx[i].rng = 0x853C49E6748FEA9BULL + (uint64_t)i;
        hx[i].dout = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 5 + i);
        avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2 + i),
                                hx_sck_hook, &hx[i]);
    }
    hx_reset_all();
    for (int i = 0; i < 5; i++) {
        meter[i].level = 0;
        meter[i].since = 0;
        meter[i].high_cycles = 0;
        /* meter 0: pump on PC0; meters 1..3: springs on PB1..PB3; meter 4: fan on PC1 */
        avr_irq_t *pin = i == 0   ? avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), 0)
                         : i == 4 ? avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), 1)
                                  : avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), i);
        avr_irq_register_notify(pin, pin_hook, &meter[i]);
    }

    fprintf(ctl, "pty %s\n", name);
    fflush(ctl);

    uint64_t start = wall_us();
    avr_cycle_count_t last_poll = 0;
    for (;;) {
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "firmware stopped (state %d) at cycle %llu\n", state,
                    (unsigned long long)avr->cycle);
            return 1;
        }
        if (avr->cycle - last_poll < 4000) { /* 250 us of simulated time */
            continue;
        }
        last_poll = avr->cycle;
        poll_pty(uart_in);
        if (poll_stdin()) {
            break;
        }
        /* Real time: never run ahead of the wall clock. */
        uint64_t sim_us = avr->cycle / (FREQ_HZ / 1000000UL);
        uint64_t wall = wall_us() - start;
        if (sim_us > wall + 1000) {
            usleep((useconds_t)(sim_us - wall));
        }
    }
    return 0;
}
