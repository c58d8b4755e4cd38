/* Processor-in-the-loop harness: the MAMR firmware (the ELF that would be flashed) on a simulated
 * ATmega328P at 16 MHz in libsimavr, its UART0 on a pseudo-terminal or on stdin/stdout, and the motor
 * and brake pins reported as the firmware drives them.  Built by `make -C firmware pil`; used by
 * mamr_cosim/hil/pil.py.  Output lines and commands: docs/firmware.md.
 *
 *   mamr_pil ELF --pty [--realtime] [--uart-lines] [--ticks] [--host-lines]   UART0 on a new pty; first line "pty PATH"
 *   mamr_pil ELF                                      lock-step: commands on stdin (run/send/reset/stack/quit)
 *
 * Stdout, one event per line (CYCLE = simulated MCU cycles since power-on, 16 per microsecond):
 *   pins CYCLE PWM DIR B1 B2   whenever what the MCU drives changes.  PWM: the duty on D10 in 1/255
 *                              (OCR1B while Timer1's compare output is on, else 0 or 255 from PORTB2);
 *                              DIR (D12), B1 (D7), B2 (D8): 0 or 1 driven; an input pin is "z" (floating)
 *                              or "u" (input with the internal pull-up on), also for PWM.
 *   uart FIRST LAST HEX        bytes the MCU sent, up to a 0x00 frame delimiter (cycles of the first and
 *                              last byte written to UDR0); lock-step mode always, pty mode with --uart-lines
 *   tick CYCLE                 (pty mode, --ticks) every millisecond of MCU time
 *   host CYCLE HEX             (pty mode, --host-lines) bytes the host wrote to the pty, as read
 *   rxc CYCLE                  (lock-step, --trace-rx) a byte became readable in UDR0 (RXC0 rose)
 *   at CYCLE                   lock-step: the end of a "run"
 *   stack BYTES                lock-step "stack": deepest stack use so far (RAM below RAMEND ever written)
 * Stderr at exit: "stats cycles=N wall_s=W speed=S max_lag_ms=L slipped_ms=T tx_dropped=B" (speed =
 * simulated / wall time; with --realtime the MCU time slips instead of catching up when the host
 * falls behind by more than SLIP_S: L the longest such stall, T their sum). */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"

#define F_CPU 16000000UL
/* ATmega328P data-space addresses */
#define PINB_ 0x23
#define DDRB_ 0x24
#define PORTB_ 0x25
#define DDRD_ 0x2A
#define PORTD_ 0x2B
#define TCCR1A_ 0x80
#define OCR1BL_ 0x8A
#define OCR1BH_ 0x8B
#define UCSR0A_ 0xC0
#define COM1B1 5
#define RXC0 7
#define RAMSTART_ 0x100
#define RAMEND_ 0x8FF
/* Uno pins of the sketch (Cytron SHIELD-MD10: PWM D10 = PB2 = OC1B, DIR D12 = PB4; brakes D7 = PD7, D8 = PB0) */
#define PWM_BIT 2
#define DIR_BIT 4
#define B1_BIT 7
#define B2_BIT 0
#define STACK_FILL 0xA5
/* real time: the MCU catches up (runs faster than 16 MHz) after falling behind the wall clock by up to this
 * much, e.g. a late wake-up from a sleep; beyond it its time slips [s] */
#define SLIP_S 0.02
/* scheduling priority of the real-time mode (nice value; needs CAP_SYS_NICE) */
#define REALTIME_NICE (-10)

static avr_t *avr;
static volatile sig_atomic_t stop;
static int xoff;
static uint8_t hostbuf[4096];   /* host -> MCU bytes not yet in the UART's fifo */
static size_t host_head, host_len;
static uint8_t txbuf[256];      /* MCU -> host bytes of the current frame */
static size_t txlen;
static avr_cycle_count_t tx_first;
static int pty_fd = -1, uart_lines = 1, trace_rx, ticks, host_lines;
static unsigned long tx_dropped;
static avr_irq_t *uart_in;
static char last_pins[64];
static uint8_t last_rxc;
static uint32_t bss_end;

static void on_xoff(avr_irq_t *irq, uint32_t value, void *param) { (void)irq; (void)param; xoff = value != 0; }
static void on_xon(avr_irq_t *irq, uint32_t value, void *param) { (void)irq; (void)param; if (value) xoff = 0; }

static void flush_uart_line(void)
{
    size_t i;
    if (!txlen)
        return;
    if (uart_lines) {
        printf("uart %llu %llu ", (unsigned long long)tx_first, (unsigned long long)avr->cycle);
        for (i = 0; i < txlen; i++)
            printf("%02x", txbuf[i]);
        putchar('\n');
    }
    txlen = 0;
}

static void on_tx(avr_irq_t *irq, uint32_t value, void *param)
{
    uint8_t b = (uint8_t)value;
    (void)irq; (void)param;
    if (pty_fd >= 0 && write(pty_fd, &b, 1) != 1)
        tx_dropped++;   /* nobody reads the pty and its buffer is full: the bytes are lost, as on a wire */
    if (!uart_lines)
        return;
    if (!txlen)
        tx_first = avr->cycle;
    txbuf[txlen++] = b;
    if (b == 0 || txlen == sizeof txbuf)
        flush_uart_line();
}

static void pin_text(char *out, int bit, uint8_t ddr, uint8_t port)
{
    if (ddr & (1 << bit))
        strcpy(out, port & (1 << bit) ? "1" : "0");
    else
        strcpy(out, port & (1 << bit) ? "u" : "z");
}

/* what the MCU drives on the four pins, from its registers */
static void pins_now(char *out)
{
    const uint8_t *d = avr->data;
    char pwm[8], dir[2], b1[2], b2[2];
    if (!(d[DDRB_] & (1 << PWM_BIT)))
        strcpy(pwm, d[PORTB_] & (1 << PWM_BIT) ? "u" : "z");
    else if (d[TCCR1A_] & (1 << COM1B1))
        sprintf(pwm, "%u", (unsigned)(d[OCR1BL_] | (d[OCR1BH_] << 8)));
    else
        strcpy(pwm, d[PORTB_] & (1 << PWM_BIT) ? "255" : "0");
    pin_text(dir, DIR_BIT, d[DDRB_], d[PORTB_]);
    pin_text(b1, B1_BIT, d[DDRD_], d[PORTD_]);
    pin_text(b2, B2_BIT, d[DDRB_], d[PORTB_]);
    sprintf(out, "%s %s %s %s", pwm, dir, b1, b2);
}

static void check_pins(void)
{
    static uint8_t last_regs[7];
    const uint8_t *d = avr->data;
    uint8_t regs[7] = {d[DDRB_], d[PORTB_], d[DDRD_], d[PORTD_], d[TCCR1A_], d[OCR1BL_], d[OCR1BH_]};
    char now[64];
    if (last_pins[0] && !memcmp(regs, last_regs, sizeof regs))
        goto rx;
    memcpy(last_regs, regs, sizeof regs);
    pins_now(now);
    if (strcmp(now, last_pins)) {
        strcpy(last_pins, now);
        printf("pins %llu %s\n", (unsigned long long)avr->cycle, now);
    }
rx:
    if (trace_rx) {
        uint8_t r = avr->data[UCSR0A_] & (1 << RXC0);
        if (r && !last_rxc)
            printf("rxc %llu\n", (unsigned long long)avr->cycle);
        last_rxc = r;
    }
}

static void feed_uart(void)
{
    while (host_len && !xoff) {
        avr_raise_irq(uart_in, hostbuf[host_head]);
        host_head = (host_head + 1) % sizeof hostbuf;
        host_len--;
    }
}

static void queue_host(const uint8_t *b, size_t n)
{
    size_t i;
    for (i = 0; i < n && host_len < sizeof hostbuf; i++) {
        hostbuf[(host_head + host_len) % sizeof hostbuf] = b[i];
        host_len++;
    }
}

/* one instruction (or one sleep/timer slice) and the pin check */
static int step(void)
{
    int state = avr_run(avr);
    check_pins();
    return state == cpu_Done || state == cpu_Crashed;
}

static void fill_stack(void)
{
    uint32_t a;
    for (a = bss_end; a <= RAMEND_; a++)
        avr->data[a] = STACK_FILL;
}

static unsigned stack_depth(void)
{
    uint32_t a = bss_end;
    /* the stack grows down from RAMEND: the lowest byte no longer holding the fill was reached */
    while (a <= RAMEND_ && avr->data[a] == STACK_FILL)
        a++;
    return RAMEND_ + 1 - a;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void on_signal(int sig) { (void)sig; stop = 1; }

static int open_pty(void)
{
    int m, s;
    struct termios t;
    if (openpty(&m, &s, NULL, NULL, NULL) < 0) {
        perror("openpty");
        exit(2);
    }
    tcgetattr(s, &t);
    cfmakeraw(&t);
    tcsetattr(s, TCSANOW, &t);
    fcntl(m, F_SETFL, fcntl(m, F_GETFL) | O_NONBLOCK);
    /* the slave stays open here too, so a client closing and reopening it never hangs the master up */
    printf("pty %s\n", ttyname(s));
    fflush(stdout);
    return m;
}

static int hexval(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* lock-step mode: the host decides when simulated time advances */
static int lockstep(void)
{
    char line[16384];
    uint8_t bytes[sizeof line / 2];
    while (fgets(line, sizeof line, stdin)) {
        if (!strncmp(line, "run ", 4)) {
            avr_cycle_count_t end = avr->cycle + strtoull(line + 4, 0, 10);
            while (avr->cycle < end) {
                feed_uart();
                if (step()) {
                    printf("crashed %llu\n", (unsigned long long)avr->cycle);
                    return 1;
                }
            }
            printf("at %llu\n", (unsigned long long)avr->cycle);
        } else if (!strncmp(line, "send ", 5)) {
            size_t n = 0;
            char *p = line + 5;
            while (hexval(p[0]) >= 0 && hexval(p[1]) >= 0) {
                bytes[n++] = (uint8_t)(hexval(p[0]) * 16 + hexval(p[1]));
                p += 2;
            }
            queue_host(bytes, n);
            feed_uart();
        } else if (!strncmp(line, "reset", 5)) {
            /* the RESET pin (an Uno resets when the host opens the port): registers to their reset values */
            avr_reset(avr);
            host_len = 0;
            txlen = 0;
            xoff = 0;
            fill_stack();
            printf("reset %llu\n", (unsigned long long)avr->cycle);
            last_pins[0] = 0;   /* always report the pins right after a reset */
            check_pins();
        } else if (!strncmp(line, "stack", 5)) {
            printf("stack %u\n", stack_depth());
        } else if (!strncmp(line, "quit", 4)) {
            break;
        } else {
            printf("error unknown command\n");
        }
        fflush(stdout);
    }
    return 0;
}

/* pty mode: UART0 on a pseudo-terminal, in real time (--realtime) or as fast as possible */
static int free_run(int realtime)
{
    const avr_cycle_count_t slice = F_CPU / 10000;   /* 100 us of MCU time between I/O checks */
    double t_start = now_s(), t0 = t_start, max_lag = 0.0, slipped = 0.0;
    avr_cycle_count_t c0 = avr->cycle, next_io = avr->cycle;
    unsigned slices = 0;
    while (!stop) {
        if (avr->cycle >= next_io) {
            uint8_t b[256];
            ssize_t n;
            next_io = avr->cycle + slice;
            if (host_len < sizeof hostbuf - sizeof b && (n = read(pty_fd, b, sizeof b)) > 0) {
                queue_host(b, (size_t)n);
                if (host_lines) {
                    ssize_t k;
                    printf("host %llu ", (unsigned long long)avr->cycle);
                    for (k = 0; k < n; k++)
                        printf("%02x", b[k]);
                    putchar('\n');
                }
            }
            feed_uart();
            if (ticks && slices % 10 == 0)
                printf("tick %llu\n", (unsigned long long)avr->cycle);
            fflush(stdout);
            if (++slices % 100 == 0) {   /* every 10 ms of MCU time: stdin closed means the parent is gone */
                struct pollfd pf = {0, POLLIN, 0};
                if (poll(&pf, 1, 0) > 0) {
                    char c[64];
                    if (read(0, c, sizeof c) <= 0)
                        break;
                }
            }
            if (realtime) {
                double sim = (double)(avr->cycle - c0) / F_CPU, wall = now_s() - t0;
                if (sim > wall + 0.0005) {
                    struct timespec ts = {0, (long)((sim - wall) * 1e9)};
                    nanosleep(&ts, NULL);
                } else if (wall - sim > SLIP_S) {
                    /* the host did not give us the CPU in time: the MCU time slips (it never runs faster
                     * than 16 MHz to catch up, which would squeeze the wall-clock gaps between the host's
                     * bytes into a few microseconds and trip the firmware's watchdog on a stall of the
                     * simulator rather than of the host) */
                    double lag = wall - sim;
                    if (lag > max_lag)
                        max_lag = lag;
                    slipped += lag;
                    t0 += lag;
                }
            }
        }
        if (step())
            break;
    }
    fflush(stdout);
    {
        double wall = now_s() - t_start, sim = (double)(avr->cycle - c0) / F_CPU;
        fprintf(stderr, "stats cycles=%llu wall_s=%.3f speed=%.3f max_lag_ms=%.1f slipped_ms=%.1f tx_dropped=%lu\n",
                (unsigned long long)avr->cycle, wall, wall > 0 ? sim / wall : 0.0, max_lag * 1e3,
                slipped * 1e3, tx_dropped);
    }
    return 0;
}

int main(int argc, char **argv)
{
    elf_firmware_t fw;
    const char *elf = NULL;
    int use_pty = 0, realtime = 0, i, rc;
    uint32_t flags = 0;
    for (i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--pty")) use_pty = 1;
        else if (!strcmp(argv[i], "--realtime")) realtime = 1;
        else if (!strcmp(argv[i], "--uart-lines")) uart_lines = 2;
        else if (!strcmp(argv[i], "--trace-rx")) trace_rx = 1;
        else if (!strcmp(argv[i], "--ticks")) ticks = 1;
        else if (!strcmp(argv[i], "--host-lines")) host_lines = 1;
        else if (argv[i][0] == '-') {
            fprintf(stderr, "mamr_pil: unknown option %s\n", argv[i]);
            return 2;
        } else elf = argv[i];
    }
    if (!elf) {
        fprintf(stderr, "usage: mamr_pil FIRMWARE.elf [--pty [--realtime] [--uart-lines] [--ticks] [--host-lines]] [--trace-rx]\n");
        return 2;
    }
    if (use_pty && uart_lines != 2)
        uart_lines = 0;
    memset(&fw, 0, sizeof fw);
    {
        /* simavr's ELF loader prints what it loads on stdout: send that to stderr, stdout carries only
         * the lines documented above */
        int saved = dup(1), bad;
        fflush(stdout);
        dup2(2, 1);
        bad = elf_read_firmware(elf, &fw) != 0;
        fflush(stdout);
        dup2(saved, 1);
        close(saved);
        if (bad) {
            fprintf(stderr, "mamr_pil: cannot read %s\n", elf);
            return 2;
        }
    }
    avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) {
        fprintf(stderr, "mamr_pil: simavr has no atmega328p\n");
        return 2;
    }
    avr_init(avr);
    avr->log = LOG_ERROR;
    fw.frequency = F_CPU;
    avr_load_firmware(avr, &fw);
    avr->frequency = F_CPU;
    bss_end = RAMSTART_ + fw.datasize + fw.bsssize;
    fill_stack();
    /* no console echo, no usleep while the firmware polls UCSR0A (simavr's defaults): MCU time must not
     * depend on the host */
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), on_tx, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), on_xoff, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), on_xon, NULL);
    if (use_pty) {   /* free-running: stop cleanly and print the stats; lock step: the default (end now) */
        signal(SIGTERM, on_signal);
        signal(SIGINT, on_signal);
    }
    signal(SIGPIPE, SIG_IGN);
    if (use_pty) {
#ifdef F_SETPIPE_SZ
        /* a reader that falls behind for a while must not stop the MCU: room for seconds of lines */
        fcntl(1, F_SETPIPE_SZ, 1 << 20);
#endif
        pty_fd = open_pty();
    }
    check_pins();   /* the power-on state: every pin an input */
    fflush(stdout);
    if (use_pty && realtime) {
        /* the real MCU has a CPU of its own: in real time the simulator should not queue behind the
         * host's other work (raised priority where allowed, e.g. as root; else it stays as it is) */
        if (setpriority(PRIO_PROCESS, 0, REALTIME_NICE) == 0)
            fprintf(stderr, "mamr_pil: running at nice %d\n", REALTIME_NICE);
    }
    rc = use_pty ? free_run(realtime) : lockstep();
    fflush(stdout);
    return rc;
}
