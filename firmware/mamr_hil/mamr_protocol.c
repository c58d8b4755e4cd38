/* MAMR link protocol core; see mamr_protocol.h and docs/protocol.md. */
#include "mamr_protocol.h"

#include <math.h>
#include <string.h>

uint16_t mamr_crc16(const uint8_t *data, size_t n, uint16_t crc)
{
    size_t i;
    int b;
    for (i = 0; i < n; i++) {
        crc ^= (uint16_t)data[i] << 8;
        for (b = 0; b < 8; b++)
            crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
    }
    return crc;
}

size_t mamr_cobs_encode(const uint8_t *in, size_t n, uint8_t *out)
{
    size_t code_at = 0, o = 1, i;
    uint8_t code = 1;
    for (i = 0; i < n; i++) {
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = in[i];
            if (++code == 0xFF) {
                out[code_at] = code;
                code_at = o++;
                code = 1;
            }
        }
    }
    out[code_at] = code;
    return o;
}

int mamr_cobs_decode(const uint8_t *in, size_t n, uint8_t *out)
{
    size_t i = 0, o = 0, end, j;
    while (i < n) {
        uint8_t code = in[i];
        if (code == 0)
            return -1;
        end = i + code;
        if (end > n)
            return -1;
        for (j = i + 1; j < end; j++) {
            if (in[j] == 0)
                return -1;
            out[o++] = in[j];
        }
        i = end;
        if (code != 0xFF && i < n)
            out[o++] = 0;
    }
    return (int)o;
}

int mamr_payload_size(uint8_t type)
{
    switch (type) {
    case MAMR_HELLO: return 13;
    case MAMR_COMMAND: return 5;
    case MAMR_SET_POSE: return 12;
    case MAMR_SAFE: return 0;
    case MAMR_GET_COUNTERS: return 0;
    case MAMR_BOOT: return 2;
    case MAMR_HELLO_ACK: return 7;
    case MAMR_TELEMETRY: return 23;
    case MAMR_COUNTERS: return 32;
    default: return -1;
    }
}

static uint8_t *put_u16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); return p + 2; }
static uint8_t *put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
    return p + 4;
}
static uint8_t *put_f32(uint8_t *p, float f) { uint32_t v; memcpy(&v, &f, 4); return put_u32(p, v); }
static uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static float get_f32(const uint8_t *p) { uint32_t v = get_u32(p); float f; memcpy(&f, &v, 4); return f; }

size_t mamr_pack(const mamr_msg *m, uint8_t *out)
{
    uint8_t *p = out;
    int k;
    *p++ = m->type;
    p = put_u16(p, m->seq);
    p = put_u32(p, m->timestamp);
    switch (m->type) {
    case MAMR_HELLO:
        *p++ = m->u.hello.version;
        p = put_u32(p, m->u.hello.period_us);
        p = put_u32(p, m->u.hello.watchdog_us);
        p = put_u32(p, m->u.hello.lead_us);
        break;
    case MAMR_COMMAND:
        p = put_f32(p, m->u.command.F_d);
        *p++ = m->u.command.brakes;
        break;
    case MAMR_SET_POSE:
        p = put_f32(p, m->u.set_pose.x);
        p = put_f32(p, m->u.set_pose.y);
        p = put_f32(p, m->u.set_pose.theta);
        break;
    case MAMR_BOOT:
        *p++ = m->u.boot.version;
        *p++ = m->u.boot.capabilities;
        break;
    case MAMR_HELLO_ACK:
        *p++ = m->u.hello_ack.version;
        *p++ = m->u.hello_ack.result;
        *p++ = m->u.hello_ack.capabilities;
        p = put_u32(p, m->u.hello_ack.watchdog_us);
        break;
    case MAMR_TELEMETRY:
        p = put_f32(p, m->u.telemetry.x);
        p = put_f32(p, m->u.telemetry.y);
        p = put_f32(p, m->u.telemetry.theta);
        p = put_f32(p, m->u.telemetry.wheel_speed_1);
        p = put_f32(p, m->u.telemetry.wheel_speed_2);
        *p++ = m->u.telemetry.status;
        p = put_u16(p, m->u.telemetry.last_seq);
        break;
    case MAMR_COUNTERS:
        for (k = 0; k < 8; k++)
            p = put_u32(p, m->u.counters.v[k]);
        break;
    default:
        break;
    }
    p = put_u16(p, mamr_crc16(out, (size_t)(p - out), 0xFFFF));
    return (size_t)(p - out);
}

int mamr_unpack(const uint8_t *body, size_t n, mamr_msg *m)
{
    const uint8_t *p;
    int size, k;
    if (n < MAMR_HEADER_SIZE + MAMR_CRC_SIZE)
        return MAMR_E_INVALID;
    if (mamr_crc16(body, n - MAMR_CRC_SIZE, 0xFFFF) != get_u16(body + n - MAMR_CRC_SIZE))
        return MAMR_E_CRC;
    size = mamr_payload_size(body[0]);
    if (size < 0 || (size_t)size != n - MAMR_HEADER_SIZE - MAMR_CRC_SIZE)
        return MAMR_E_INVALID;
    memset(m, 0, sizeof *m);
    m->type = body[0];
    m->seq = get_u16(body + 1);
    m->timestamp = get_u32(body + 3);
    p = body + MAMR_HEADER_SIZE;
    switch (m->type) {
    case MAMR_HELLO:
        m->u.hello.version = p[0];
        m->u.hello.period_us = get_u32(p + 1);
        m->u.hello.watchdog_us = get_u32(p + 5);
        m->u.hello.lead_us = get_u32(p + 9);
        break;
    case MAMR_COMMAND:
        m->u.command.F_d = get_f32(p);
        m->u.command.brakes = p[4];
        break;
    case MAMR_SET_POSE:
        m->u.set_pose.x = get_f32(p);
        m->u.set_pose.y = get_f32(p + 4);
        m->u.set_pose.theta = get_f32(p + 8);
        break;
    case MAMR_BOOT:
        m->u.boot.version = p[0];
        m->u.boot.capabilities = p[1];
        break;
    case MAMR_HELLO_ACK:
        m->u.hello_ack.version = p[0];
        m->u.hello_ack.result = p[1];
        m->u.hello_ack.capabilities = p[2];
        m->u.hello_ack.watchdog_us = get_u32(p + 3);
        break;
    case MAMR_TELEMETRY:
        m->u.telemetry.x = get_f32(p);
        m->u.telemetry.y = get_f32(p + 4);
        m->u.telemetry.theta = get_f32(p + 8);
        m->u.telemetry.wheel_speed_1 = get_f32(p + 12);
        m->u.telemetry.wheel_speed_2 = get_f32(p + 16);
        m->u.telemetry.status = p[20];
        m->u.telemetry.last_seq = get_u16(p + 21);
        break;
    case MAMR_COUNTERS:
        for (k = 0; k < 8; k++)
            m->u.counters.v[k] = get_u32(p + 4 * k);
        break;
    default:
        break;
    }
    return MAMR_OK;
}

size_t mamr_encode(const mamr_msg *m, uint8_t *out)
{
    uint8_t body[MAMR_HEADER_SIZE + MAMR_MAX_PAYLOAD + MAMR_CRC_SIZE];
    size_t n = mamr_pack(m, body);
    size_t k = mamr_cobs_encode(body, n, out);
    out[k++] = 0;
    return k;
}

int mamr_command_valid(const mamr_msg *m)
{
    float f = m->u.command.F_d;
    return isfinite(f) && fabsf(f) <= 1000.0f && !(m->u.command.brakes & ~(MAMR_BRAKE_1 | MAMR_BRAKE_2));
}

void mamr_decoder_init(mamr_decoder *d)
{
    memset(d, 0, sizeof *d);
}

int mamr_decoder_feed(mamr_decoder *d, uint8_t byte, mamr_msg *m)
{
    uint8_t body[MAMR_MAX_FRAME];
    int n, r;
    if (byte != 0) {
        if (d->overrun)
            return 0;
        if (d->len >= MAMR_MAX_FRAME) {
            d->overrun = 1;
            d->len = 0;
            return 0;
        }
        d->buf[d->len++] = byte;
        return 0;
    }
    if (d->overrun) {
        d->overrun = 0;
        d->overruns++;
        return 0;
    }
    if (d->len == 0)
        return 0;
    n = mamr_cobs_decode(d->buf, d->len, body);
    d->len = 0;
    if (n < 0) {
        d->framing_errors++;
        return 0;
    }
    r = mamr_unpack(body, (size_t)n, m);
    if (r == MAMR_E_CRC) {
        d->crc_errors++;
        return 0;
    }
    if (r != MAMR_OK) {
        d->invalid++;
        return 0;
    }
    d->rx_ok++;
    return 1;
}
