/* gcc test of the C protocol core and device logic against the shared vectors.
 * Build and run: gcc -std=c99 -I../mamr_hil ../mamr_hil/mamr_protocol.c ../mamr_hil/mamr_device.c
 *                test_vectors.c -lm -o test_vectors && ./test_vectors vectors.txt
 * Prints one line per failure and a summary; exit status 0 only if every vector passes. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mamr_device.h"
#include "mamr_protocol.h"

#define MAXB 4096

static int failures, checked, lineno;

static void fail(const char *what, const char *got, const char *want)
{
    failures++;
    printf("line %d: %s: got %s, expected %s\n", lineno, what, got, want);
}

static size_t unhex(const char *s, uint8_t *out)
{
    size_t n = 0;
    if (strcmp(s, "-") == 0)
        return 0;
    while (s[0] && s[1]) {
        unsigned v;
        sscanf(s, "%2x", &v);
        out[n++] = (uint8_t)v;
        s += 2;
    }
    return n;
}

static void tohex(const uint8_t *b, size_t n, char *out)
{
    size_t i;
    if (n == 0) {
        strcpy(out, "-");
        return;
    }
    for (i = 0; i < n; i++)
        sprintf(out + 2 * i, "%02x", b[i]);
    out[2 * n] = 0;
}

static void f32hex(float f, char *out)
{
    uint8_t b[4];
    uint32_t v;
    memcpy(&v, &f, 4);
    b[0] = (uint8_t)(v >> 24); b[1] = (uint8_t)(v >> 16); b[2] = (uint8_t)(v >> 8); b[3] = (uint8_t)v;
    tohex(b, 4, out);
}

static float hexf32(const char *s)
{
    uint8_t b[4];
    uint32_t v;
    float f;
    unhex(s, b);
    v = ((uint32_t)b[0] << 24) | ((uint32_t)b[1] << 16) | ((uint32_t)b[2] << 8) | b[3];
    memcpy(&f, &v, 4);
    return f;
}

/* the fields of a message as the vectors spell them */
static void fields_text(const mamr_msg *m, char *out)
{
    char f[5][16];
    int k;
    out[0] = 0;
    switch (m->type) {
    case MAMR_HELLO:
        sprintf(out, "%u %lu %lu %lu", m->u.hello.version, (unsigned long)m->u.hello.period_us,
                (unsigned long)m->u.hello.watchdog_us, (unsigned long)m->u.hello.lead_us);
        break;
    case MAMR_COMMAND:
        f32hex(m->u.command.F_d, f[0]);
        sprintf(out, "%s %u", f[0], m->u.command.brakes);
        break;
    case MAMR_SET_POSE:
        f32hex(m->u.set_pose.x, f[0]); f32hex(m->u.set_pose.y, f[1]); f32hex(m->u.set_pose.theta, f[2]);
        sprintf(out, "%s %s %s", f[0], f[1], f[2]);
        break;
    case MAMR_BOOT:
        sprintf(out, "%u %u", m->u.boot.version, m->u.boot.capabilities);
        break;
    case MAMR_HELLO_ACK:
        sprintf(out, "%u %u %u %lu", m->u.hello_ack.version, m->u.hello_ack.result,
                m->u.hello_ack.capabilities, (unsigned long)m->u.hello_ack.watchdog_us);
        break;
    case MAMR_TELEMETRY:
        f32hex(m->u.telemetry.x, f[0]); f32hex(m->u.telemetry.y, f[1]); f32hex(m->u.telemetry.theta, f[2]);
        f32hex(m->u.telemetry.wheel_speed_1, f[3]); f32hex(m->u.telemetry.wheel_speed_2, f[4]);
        sprintf(out, "%s %s %s %s %s %u %u", f[0], f[1], f[2], f[3], f[4], m->u.telemetry.status,
                m->u.telemetry.last_seq);
        break;
    case MAMR_COUNTERS:
        for (k = 0; k < 8; k++)
            sprintf(out + strlen(out), k ? " %lu" : "%lu", (unsigned long)m->u.counters.v[k]);
        break;
    default:
        break;
    }
}

/* fill a message from the vector's field tokens */
static void fields_parse(mamr_msg *m, char **tok)
{
    int k;
    switch (m->type) {
    case MAMR_HELLO:
        m->u.hello.version = (uint8_t)strtoul(tok[0], 0, 10);
        m->u.hello.period_us = strtoul(tok[1], 0, 10);
        m->u.hello.watchdog_us = strtoul(tok[2], 0, 10);
        m->u.hello.lead_us = strtoul(tok[3], 0, 10);
        break;
    case MAMR_COMMAND:
        m->u.command.F_d = hexf32(tok[0]);
        m->u.command.brakes = (uint8_t)strtoul(tok[1], 0, 10);
        break;
    case MAMR_SET_POSE:
        m->u.set_pose.x = hexf32(tok[0]); m->u.set_pose.y = hexf32(tok[1]); m->u.set_pose.theta = hexf32(tok[2]);
        break;
    case MAMR_BOOT:
        m->u.boot.version = (uint8_t)strtoul(tok[0], 0, 10);
        m->u.boot.capabilities = (uint8_t)strtoul(tok[1], 0, 10);
        break;
    case MAMR_HELLO_ACK:
        m->u.hello_ack.version = (uint8_t)strtoul(tok[0], 0, 10);
        m->u.hello_ack.result = (uint8_t)strtoul(tok[1], 0, 10);
        m->u.hello_ack.capabilities = (uint8_t)strtoul(tok[2], 0, 10);
        m->u.hello_ack.watchdog_us = strtoul(tok[3], 0, 10);
        break;
    case MAMR_TELEMETRY:
        m->u.telemetry.x = hexf32(tok[0]); m->u.telemetry.y = hexf32(tok[1]);
        m->u.telemetry.theta = hexf32(tok[2]); m->u.telemetry.wheel_speed_1 = hexf32(tok[3]);
        m->u.telemetry.wheel_speed_2 = hexf32(tok[4]);
        m->u.telemetry.status = (uint8_t)strtoul(tok[5], 0, 10);
        m->u.telemetry.last_seq = (uint16_t)strtoul(tok[6], 0, 10);
        break;
    case MAMR_COUNTERS:
        for (k = 0; k < 8; k++)
            m->u.counters.v[k] = strtoul(tok[k], 0, 10);
        break;
    default:
        break;
    }
}

/* the fixed robot of the vectors (mamr_cosim.hil.vectors.VectorHardware) */
typedef struct {
    float pose[3], wheels[2], force;
    int b1, b2;
    uint8_t tx[MAXB];
    size_t ntx;
} test_hw;

static void hw_actuate(void *c, float f, int b1, int b2) { test_hw *h = c; h->force = f; h->b1 = b1; h->b2 = b2; }
static void hw_sense(void *c, float out[5])
{
    test_hw *h = c;
    out[0] = h->pose[0]; out[1] = h->pose[1]; out[2] = h->pose[2]; out[3] = h->wheels[0]; out[4] = h->wheels[1];
}
static void hw_set_pose(void *c, float x, float y, float th) { test_hw *h = c; h->pose[0] = x; h->pose[1] = y; h->pose[2] = th; }
static void hw_write(void *c, const uint8_t *d, size_t n) { test_hw *h = c; memcpy(h->tx + h->ntx, d, n); h->ntx += n; }

static test_hw thw;
static mamr_hw hw = {hw_actuate, hw_sense, hw_set_pose, hw_write, &thw, 0};
static mamr_device dev;

static void check_dev_state(char **tok)
{
    char got[64], want[64], f[16];
    float force;
    int b1, b2;
    mamr_dev_outputs(&dev, &force, &b1, &b2);
    f32hex(force, f);
    sprintf(got, "%s %d %d %u", f, b1, b2, mamr_dev_status(&dev));
    sprintf(want, "%s %s %s %s", tok[0], tok[1], tok[2], tok[3]);
    if (strcmp(got, want) || thw.force != force || thw.b1 != b1 || thw.b2 != b2)
        fail("device outputs/status", got, want);
}

static void check_tx(const char *want)
{
    static char got[2 * MAXB + 1];
    tohex(thw.tx, thw.ntx, got);
    if (strcmp(got, want))
        fail("device sent", got, want);
    thw.ntx = 0;
}

int main(int argc, char **argv)
{
    static char line[16384];
    static uint8_t a[MAXB], b[MAXB];
    static char ha[2 * MAXB + 1];
    char *tok[64];
    FILE *fp = fopen(argc > 1 ? argv[1] : "vectors.txt", "r");
    if (!fp) {
        perror("vectors");
        return 2;
    }
    while (fgets(line, sizeof line, fp)) {
        int nt = 0;
        char *p = strtok(line, " \n");
        lineno++;
        while (p && nt < 64) {
            tok[nt++] = p;
            p = strtok(0, " \n");
        }
        if (nt == 0 || tok[0][0] == '#')
            continue;
        checked++;
        if (!strcmp(tok[0], "crc")) {
            size_t n = unhex(tok[1], a);
            char got[8];
            sprintf(got, "%04x", mamr_crc16(a, n, 0xFFFF));
            if (strcmp(got, tok[2])) fail("crc", got, tok[2]);
        } else if (!strcmp(tok[0], "cobs")) {
            size_t n = unhex(tok[1], a), k = mamr_cobs_encode(a, n, b);
            int d;
            tohex(b, k, ha);
            if (strcmp(ha, tok[2])) fail("cobs encode", ha, tok[2]);
            d = mamr_cobs_decode(b, k, a + 2048);
            if (d != (int)n || memcmp(a, a + 2048, n)) fail("cobs decode", "different", tok[1]);
        } else if (!strcmp(tok[0], "frame")) {
            mamr_msg m, d;
            mamr_decoder dec;
            size_t n = unhex(tok[1], a), k, i;
            char want[512], got[512];
            int ok = 0;
            memset(&m, 0, sizeof m);
            m.type = (uint8_t)strtoul(tok[2], 0, 10);
            m.seq = (uint16_t)strtoul(tok[3], 0, 10);
            m.timestamp = strtoul(tok[4], 0, 10);
            fields_parse(&m, tok + 5);
            k = mamr_encode(&m, b);
            tohex(b, k, ha);
            if (strcmp(ha, tok[1])) fail("encode", ha, tok[1]);
            mamr_decoder_init(&dec);
            for (i = 0; i < n; i++)
                ok += mamr_decoder_feed(&dec, a[i], &d);
            want[0] = 0;
            for (i = 5; i < (size_t)nt; i++)
                sprintf(want + strlen(want), i > 5 ? " %s" : "%s", tok[i]);
            fields_text(&d, got);
            if (ok != 1 || d.type != m.type || d.seq != m.seq || d.timestamp != m.timestamp || strcmp(got, want))
                fail("decode", got, want);
        } else if (!strcmp(tok[0], "stream")) {
            mamr_decoder dec;
            mamr_msg m;
            size_t n = unhex(tok[1], a), i;
            char got[8192], want[8192];
            mamr_decoder_init(&dec);
            got[0] = 0;
            for (i = 0; i < n; i++)
                if (mamr_decoder_feed(&dec, a[i], &m))
                    sprintf(got + strlen(got), "%s%u:%u", got[0] ? "," : "", m.type, m.seq);
            if (!got[0]) strcpy(got, "-");
            sprintf(got + strlen(got), " %lu %lu %lu %lu %lu", (unsigned long)dec.rx_ok,
                    (unsigned long)dec.crc_errors, (unsigned long)dec.framing_errors,
                    (unsigned long)dec.invalid, (unsigned long)dec.overruns);
            sprintf(want, "%s %s %s %s %s %s", tok[7], tok[2], tok[3], tok[4], tok[5], tok[6]);
            if (strcmp(got, want)) fail("stream", got, want);
        } else if (!strcmp(tok[0], "dev")) {
            uint32_t t = strtoul(tok[2], 0, 10);
            if (!strcmp(tok[1], "boot")) {
                memset(&thw, 0, sizeof thw);
                thw.pose[0] = 0.5f; thw.pose[1] = -0.25f; thw.pose[2] = 1.5f;
                thw.wheels[0] = 0.125f; thw.wheels[1] = -0.0625f;
                hw.capabilities = (uint8_t)strtoul(tok[3], 0, 10);
                mamr_dev_boot(&dev, &hw, t);
                check_tx(tok[4]);
            } else if (!strcmp(tok[1], "rx")) {
                size_t n = unhex(tok[3], a), i;
                for (i = 0; i < n; i++)
                    mamr_dev_rx(&dev, a[i], t);
                check_tx(tok[4]);
                check_dev_state(tok + 5);
            } else {
                mamr_dev_poll(&dev, t);
                check_tx(tok[3]);
                check_dev_state(tok + 4);
            }
        } else {
            fail("vector kind", tok[0], "crc/cobs/frame/stream/dev");
        }
    }
    fclose(fp);
    printf("%d vectors, %d failures\n", checked, failures);
    return failures ? 1 : (checked ? 0 : 3);
}
