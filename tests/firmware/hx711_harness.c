/*
 * hx711_harness.c - runs the real slipper firmware (an ATmega328P ELF) in simavr, emulates the
 * eight HX711 amplifiers on its pins, and connects its UART to a raw pty of our own.
 *
 *   hx711_harness FIRMWARE.elf [--seconds S] [--dead K@N] [--corrupt-every N] [--link PATH]
 *
 * HX711 model (per channel k): a conversion completes every 12.5 ms (80 samples/s) when the
 * chip's RATE input (PD3) is driven high, every 100 ms (10 samples/s) when it is not; each chip
 * runs on its own oscillator, with its own phase and a period up to 0.9 % off nominal. When a
 * conversion completes DOUT goes low (ready). Each SCK rising edge shifts the next of 24 bits
 * out, MSB first, and DOUT shows it 2 cycles (125 ns) later: the datasheet's 0.1 us "data valid"
 * delay, so firmware that samples DOUT too early reads the previous bit. The 25th rising edge
 * selects channel A / gain 128 and DOUT goes high until the next conversion. A chip clocked
 * while not ready ignores the pulses; a chip that becomes ready in the middle of a read starts
 * shifting at the next pulse and carries on at the next read (a misaligned value the firmware
 * must not report as good). The value of conversion n of channel k is
 *     k * 1000000 - 4000000 + n      (24-bit two's complement; channels 0..3 negative)
 * so the host test can tell the channel and the conversion from every value it decodes.
 *
 * Timing checks: SCK high >= 4 cycles (0.25 us >= the datasheet's 0.2 us) and < 800 cycles
 * (50 us); SCK low >= 4 cycles within a read; exactly 25 pulses per read. Also reported: the
 * UART's baud divisor (UBRR0, U2X0) and conversions made at 10 samples/s. Printed at exit.
 *
 * Faults: --dead K@N  channel K stops converting from its conversion N (DOUT stays high);
 *         --dead all@N  every channel does;
 *         --flaky K  channel K misses 3 of every 8 conversions (a bad contact);
 *         --mid-read K  channel K only ever becomes ready at the 10th pulse of a read: the
 *                    worst case of a chip finishing its conversion while the others are read;
 *         --corrupt-every N  every Nth byte from the UART reaches the pty with one bit flipped.
 *
 * The pty: opened here, slave set to raw mode and kept open; its path is printed to stderr as
 * "PTY /dev/pts/N" (and symlinked at --link PATH). Bytes are written with blocking writes, so a
 * slow reader slows the simulation instead of losing data. libsimavr prints to stdout; all of
 * this program's own output goes to stderr. SIGTERM/SIGINT end the run and print the summary.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>
#include <termios.h>
#include <unistd.h>

#include <simavr/avr_extint.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_irq.h>
#include <simavr/sim_cycle_timers.h>

#define F_CPU_HZ 16000000UL
#define CHANNELS 8
#define PERIOD_CYCLES (F_CPU_HZ / 80UL) /* 200000 */
#define MIN_HIGH_CYCLES 4
#define MAX_HIGH_CYCLES 800
#define BURST_GAP_CYCLES 1600 /* 100 us without SCK: the read is over */

typedef struct {
    int k;
    int ready;         /* data waiting or being shifted (DOUT low before the first pulse) */
    int bit;           /* pulses received in the current read (continues across bursts) */
    int32_t data;      /* value being shifted out */
    long conversions;  /* conversions done */
    long dead_from;    /* conversion index from which it is dead, -1 = never */
    int flaky;         /* misses 3 of every 8 conversions */
    int mid_read;      /* becomes ready only at the 10th pulse of a read */
    int armed;         /* mid_read: a conversion is done, waiting for that pulse */
    int pending_level; /* DOUT level to show 2 cycles after a rising edge */
    avr_cycle_count_t period;
    avr_irq_t *dout;
} hx711_t;

static avr_t *avr;
static hx711_t chips[CHANNELS];
static int master_fd = -1, slave_fd = -1;
static volatile sig_atomic_t stop_now = 0;
static long corrupt_every = 0, uart_bytes = 0, corrupted = 0;
static int uart_xon = 1;

static avr_cycle_count_t sck_rise_at = 0, sck_fall_at = 0, last_edge_at = 0;
static int sck_level = 0;
static long pulses = 0, bursts = 0, bad_bursts = 0, burst_pulses = 0;
static long short_high = 0, long_high = 0, short_low = 0, slow_conversions = 0;
static avr_cycle_count_t min_high = (avr_cycle_count_t)-1, max_high = 0;
static avr_irq_t *rate_pin;
static int rate_level = 0;

static void set_dout(hx711_t *c, int level) { avr_raise_irq(c->dout, level); }

static int32_t pattern(int k, long n) { return (int32_t)(k * 1000000L - 4000000L + n); }

static avr_cycle_count_t convert(avr_t *a, avr_cycle_count_t when, void *param) {
    (void)a;
    hx711_t *c = (hx711_t *)param;
    long n = c->conversions++;
    /* RATE low: the chip converts at 10 samples/s, 8 times slower */
    avr_cycle_count_t next = rate_level ? c->period : c->period * 8;
    if (!rate_level) slow_conversions++;
    int missed = (c->dead_from >= 0 && n >= c->dead_from) || (c->flaky && (n % 8) < 3);
    if (missed) {
        if (c->bit == 0) {
            c->ready = 0;
            set_dout(c, 1);
        }
    } else if (c->bit == 0) { /* the data never changes in the middle of a read */
        c->data = pattern(c->k, n);
        if (c->mid_read) {
            c->armed = 1;
        } else {
            c->ready = 1;
            set_dout(c, 0);
        }
    }
    return when + next;
}

static avr_cycle_count_t show_dout(avr_t *a, avr_cycle_count_t when, void *param) {
    (void)a;
    (void)when;
    hx711_t *c = (hx711_t *)param;
    set_dout(c, c->pending_level);
    return 0; /* one shot */
}

static void end_burst(void) {
    if (burst_pulses) {
        bursts++;
        if (burst_pulses != 25) bad_bursts++;
    }
    burst_pulses = 0;
    /* a chip that was part-way through its 25 pulses stays there: it goes on at the next read */
}

static void rate_changed(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    rate_level = value ? 1 : 0;
}

static void sck_changed(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    avr_cycle_count_t now = avr->cycle;
    if (value && !sck_level) { /* rising edge */
        if (burst_pulses && now - last_edge_at > BURST_GAP_CYCLES) end_burst();
        else if (burst_pulses && now - sck_fall_at < MIN_HIGH_CYCLES) short_low++;
        sck_rise_at = now;
        pulses++;
        burst_pulses++;
        for (int k = 0; k < CHANNELS; k++) {
            hx711_t *c = &chips[k];
            if (c->armed && burst_pulses == 10) { /* ready now, in the middle of this read */
                c->armed = 0;
                c->ready = 1;
                c->pending_level = 0;
                avr_cycle_timer_register(avr, 2, show_dout, c);
                continue;
            }
            if (!c->ready) continue; /* not ready: DOUT stays high, nothing shifts */
            if (c->bit < 24) {
                c->pending_level = (int)(((uint32_t)c->data >> (23 - c->bit)) & 1u);
                c->bit++;
            } else { /* 25th pulse: gain 128, data consumed */
                c->ready = 0;
                c->bit = 0;
                c->pending_level = 1;
            }
            /* DOUT follows 2 cycles after the edge (data valid 0.1 us after it) */
            avr_cycle_timer_register(avr, 2, show_dout, c);
        }
    } else if (!value && sck_level) { /* falling edge */
        avr_cycle_count_t high = now - sck_rise_at;
        if (high < min_high) min_high = high;
        if (high > max_high) max_high = high;
        if (high < MIN_HIGH_CYCLES) short_high++;
        if (high >= MAX_HIGH_CYCLES) long_high++;
        sck_fall_at = now;
    }
    sck_level = value ? 1 : 0;
    last_edge_at = now;
}

static void uart_out(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    uint8_t b = (uint8_t)value;
    uart_bytes++;
    if (corrupt_every > 0 && uart_bytes % corrupt_every == 0) {
        b ^= (uint8_t)(1u << (uart_bytes / corrupt_every % 8));
        corrupted++;
    }
    for (;;) {
        ssize_t w = write(master_fd, &b, 1);
        if (w == 1) return;
        if (w < 0 && errno == EINTR) {
            if (stop_now) return;
            continue;
        }
        stop_now = 1; /* the reader went away */
        return;
    }
}

static void uart_xon_cb(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq; (void)value; (void)param;
    uart_xon = 1;
}

static void uart_xoff_cb(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq; (void)value; (void)param;
    uart_xon = 0;
}

static avr_irq_t *uart_in;

static void poll_pty_input(void) {
    if (!uart_xon) return;
    fd_set rd;
    struct timeval tv = {0, 0};
    FD_ZERO(&rd);
    FD_SET(master_fd, &rd);
    if (select(master_fd + 1, &rd, NULL, NULL, &tv) > 0) {
        uint8_t b;
        if (read(master_fd, &b, 1) == 1) avr_raise_irq(uart_in, b);
    }
}

static void on_signal(int sig) { (void)sig; stop_now = 1; }

static int open_pty(const char *link_path) {
    master_fd = posix_openpt(O_RDWR | O_NOCTTY);
    if (master_fd < 0 || grantpt(master_fd) || unlockpt(master_fd)) return -1;
    const char *name = ptsname(master_fd);
    if (!name) return -1;
    slave_fd = open(name, O_RDWR | O_NOCTTY); /* kept open: the reader never sees EOF/EIO */
    if (slave_fd < 0) return -1;
    struct termios t;
    if (tcgetattr(slave_fd, &t) == 0) {
        cfmakeraw(&t);
        tcsetattr(slave_fd, TCSANOW, &t);
    }
    if (link_path) {
        unlink(link_path);
        if (symlink(name, link_path) != 0) perror("symlink");
    }
    fprintf(stderr, "PTY %s\n", name);
    fflush(stderr);
    return 0;
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s FIRMWARE.elf [--seconds S] [--dead K@N] "
                        "[--corrupt-every N] [--link PATH]\n", argv[0]);
        return 2;
    }
    const char *elf = argv[1], *link_path = NULL;
    double seconds = 0;
    long dead_k = -1, dead_n = -1, flaky_k = -1, mid_k = -1;
    for (int i = 2; i < argc; i++) {
        if (!strcmp(argv[i], "--seconds") && i + 1 < argc) seconds = atof(argv[++i]);
        else if (!strcmp(argv[i], "--dead") && i + 1 < argc) {
            const char *spec = argv[++i];
            if (sscanf(spec, "all@%ld", &dead_n) == 1) dead_k = -2;
            else if (sscanf(spec, "%ld@%ld", &dead_k, &dead_n) != 2) return 2;
        } else if (!strcmp(argv[i], "--flaky") && i + 1 < argc) {
            flaky_k = atol(argv[++i]);
        } else if (!strcmp(argv[i], "--mid-read") && i + 1 < argc) {
            mid_k = atol(argv[++i]);
        } else if (!strcmp(argv[i], "--corrupt-every") && i + 1 < argc) {
            corrupt_every = atol(argv[++i]);
        } else if (!strcmp(argv[i], "--link") && i + 1 < argc) link_path = argv[++i];
        else { fprintf(stderr, "unknown option %s\n", argv[i]); return 2; }
    }
    /* No SA_RESTART: a blocking write() to a pty nobody reads returns EINTR on SIGTERM, so the
       harness can always be stopped. */
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw)) { fprintf(stderr, "cannot read %s\n", elf); return 1; }
    avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) { fprintf(stderr, "simavr has no atmega328p\n"); return 1; }
    avr_init(avr);
    avr->frequency = F_CPU_HZ;
    avr_load_firmware(avr, &fw);
    /* Level-triggered INT0/INT1 polling would slow the simulation ~4x; the firmware uses none. */
    avr_extint_set_strict_lvl_trig(avr, 0, 0);
    avr_extint_set_strict_lvl_trig(avr, 1, 0);

    if (open_pty(link_path)) { perror("pty"); return 1; }

    for (int k = 0; k < CHANNELS; k++) {
        hx711_t *c = &chips[k];
        memset(c, 0, sizeof *c);
        c->k = k;
        c->dead_from = (k == dead_k || dead_k == -2) ? dead_n : -1;
        c->flaky = (k == flaky_k);
        c->mid_read = (k == mid_k);
        /* own oscillators: periods from -0.875 % to +0.875 % of nominal */
        c->period = (avr_cycle_count_t)((double)PERIOD_CYCLES * (1.0 + (k - 3.5) * 0.0025));
        c->dout = k < 6 ? avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), k)
                        : avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), k - 6);
        set_dout(c, 1); /* converting: not ready */
        /* each chip runs on its own oscillator: a different phase per channel */
        avr_cycle_timer_register(avr, PERIOD_CYCLES + (avr_cycle_count_t)k * 9973u, convert, c);
    }
    rate_pin = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 3);
    avr_irq_register_notify(rate_pin, rate_changed, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2), sck_changed,
                            NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_out, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            uart_xon_cb, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            uart_xoff_cb, NULL);
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    /* No echo of the UART to stdout, and no usleep() when the firmware polls its receiver
       (Serial.available() in the wait loop would otherwise slow the simulation down). */
    uint32_t uflags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &uflags);
    uflags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &uflags);

    avr_cycle_count_t limit = seconds > 0 ? (avr_cycle_count_t)(seconds * F_CPU_HZ) : 0;
    long steps = 0;
    int state = cpu_Running;
    while (!stop_now) {
        state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) break;
        if ((++steps & 0x3FF) == 0) {
            poll_pty_input();
            if (limit && avr->cycle >= limit) break;
        }
    }
    /* a read the stop cut short is not a bad read: only a finished one is counted (the stop
       comes at any point of the firmware's loop, mid-read now and then on a busy machine) */
    if (burst_pulses == 25) end_burst();
    burst_pulses = 0;
    /* the UART's divisor as the firmware set it: baud = F_CPU / ((U2X ? 8 : 16) * (UBRR + 1)) */
    unsigned ubrr = (unsigned)avr->data[0xC4] | ((unsigned)(avr->data[0xC5] & 0x0F) << 8);
    int u2x = (avr->data[0xC0] >> 1) & 1;
    double baud = (double)F_CPU_HZ / ((u2x ? 8.0 : 16.0) * (ubrr + 1));
    fprintf(stderr,
            "SUMMARY sim_s=%.3f pulses=%ld reads=%ld bad_reads=%ld sck_high_min=%llu "
            "sck_high_max=%llu short_high=%ld long_high=%ld short_low=%ld uart_bytes=%ld "
            "corrupted=%ld conversions0=%ld slow_conversions=%ld ubrr=%u u2x=%d baud=%.0f "
            "state=%d\n",
            (double)avr->cycle / F_CPU_HZ, pulses, bursts, bad_bursts,
            (unsigned long long)(min_high == (avr_cycle_count_t)-1 ? 0 : min_high),
            (unsigned long long)max_high, short_high, long_high, short_low, uart_bytes,
            corrupted, chips[0].conversions, slow_conversions, ubrr, u2x, baud, state);
    fflush(stderr);
    if (link_path) unlink(link_path);
    close(master_fd);
    close(slave_fd);
    return state == cpu_Crashed ? 1 : 0;
}
