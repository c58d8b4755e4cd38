/* MAMR device logic; see mamr_device.h and docs/protocol.md. */
#include "mamr_device.h"

#include <math.h>
#include <string.h>

static int after(uint32_t a, uint32_t b) { return (uint32_t)(a - b) < 0x80000000UL; }

/* most a late command moves the telemetry sampling grid later [us] (tracks clock drift, not stalls) */
#define SAMPLE_SLEW_US 10

void mamr_dev_outputs(const mamr_device *d, float *force, int *brake_1, int *brake_2)
{
    if (d->latched || !d->commanded) {
        *force = 0.0f;
        *brake_1 = *brake_2 = 1;
    } else {
        *force = d->force;
        *brake_1 = (d->brakes & MAMR_BRAKE_1) != 0;
        *brake_2 = (d->brakes & MAMR_BRAKE_2) != 0;
    }
}

static void drive(mamr_device *d)
{
    float f;
    int b1, b2;
    mamr_dev_outputs(d, &f, &b1, &b2);
    d->hw->actuate(d->hw->ctx, f, b1, b2);
}

uint8_t mamr_dev_status(const mamr_device *d)
{
    float f;
    int b1, b2;
    uint8_t s = 0;
    mamr_dev_outputs(d, &f, &b1, &b2);
    if (d->armed) s |= MAMR_ST_ARMED;
    if (d->latched) s |= MAMR_ST_SAFE;
    if (d->watchdog_tripped) s |= MAMR_ST_WATCHDOG;
    if (b1) s |= MAMR_ST_BRAKE_1;
    if (b2) s |= MAMR_ST_BRAKE_2;
    if (d->commanded) s |= MAMR_ST_COMMANDED;
    if (d->hw->capabilities & MAMR_CAP_WHEEL_SPEEDS) s |= MAMR_ST_WHEEL_SPEEDS;
    if (d->hw->capabilities & MAMR_CAP_POSE) s |= MAMR_ST_POSE_VALID;
    return s;
}

static void send(mamr_device *d, mamr_msg *m, uint32_t now_us)
{
    uint8_t wire[MAMR_MAX_WIRE];
    size_t n;
    m->seq = d->tx_seq++;
    m->timestamp = now_us;
    n = mamr_encode(m, wire);
    d->hw->write(d->hw->ctx, wire, n);
}

static void telemetry(mamr_device *d, uint32_t now_us)
{
    mamr_msg m;
    float s[5];
    memset(&m, 0, sizeof m);
    d->hw->sense(d->hw->ctx, s);
    m.type = MAMR_TELEMETRY;
    m.u.telemetry.x = s[0];
    m.u.telemetry.y = s[1];
    m.u.telemetry.theta = s[2];
    m.u.telemetry.wheel_speed_1 = s[3];
    m.u.telemetry.wheel_speed_2 = s[4];
    m.u.telemetry.status = mamr_dev_status(d);
    m.u.telemetry.last_seq = d->last_seq;
    send(d, &m, now_us);
}

/* the periodic telemetry, on a fixed grid of the device clock */
static void sample(mamr_device *d, uint32_t now_us)
{
    uint32_t nxt;
    telemetry(d, now_us);
    nxt = d->next_tlm_us + d->period_us;
    if (after(now_us, nxt))     /* fell a period or more behind: skip, keeping the phase */
        nxt += ((uint32_t)(now_us - nxt) / d->period_us + 1) * d->period_us;
    d->next_tlm_us = nxt;
}

/* put the sampling grid lead before the host's next communication point: the earliest command
 * arrival sets the phase; a late one moves it by at most SAMPLE_SLEW_US (clock drift) */
static void align(mamr_device *d, uint32_t now_us, int first)
{
    uint32_t cand = now_us + d->period_us - d->lead_us;
    /* a sample due now and not yet sent (the command came in the same pass) is this period's:
     * the command places the one after it */
    uint32_t back = (int32_t)(d->next_tlm_us - now_us) <= 0 ? d->period_us : 0;
    int32_t diff = (int32_t)(cand - d->next_tlm_us - back);
    if (first)
        d->next_tlm_us = cand;
    else if (diff < 0)
        d->next_tlm_us = cand - back;
    else
        d->next_tlm_us += (uint32_t)(diff < SAMPLE_SLEW_US ? diff : SAMPLE_SLEW_US);
}

static void latch(mamr_device *d, int watchdog)
{
    d->latched = 1;
    if (watchdog) {
        d->watchdog_tripped = 1;
        d->counters[MAMR_C_WATCHDOG]++;
    }
    drive(d);
}

void mamr_dev_boot(mamr_device *d, const mamr_hw *hw, uint32_t now_us)
{
    mamr_msg m;
    memset(d, 0, sizeof *d);
    d->hw = hw;
    mamr_decoder_init(&d->decoder);
    d->latched = 1;
    d->brakes = MAMR_BRAKE_1 | MAMR_BRAKE_2;
    drive(d);
    memset(&m, 0, sizeof m);
    m.type = MAMR_BOOT;
    m.u.boot.version = MAMR_PROTOCOL_VERSION;
    m.u.boot.capabilities = hw->capabilities;
    send(d, &m, now_us);
}

static void handle(mamr_device *d, const mamr_msg *in, uint32_t now_us)
{
    mamr_msg m;
    memset(&m, 0, sizeof m);
    switch (in->type) {
    case MAMR_HELLO: {
        uint8_t result;
        if (in->u.hello.version != MAMR_PROTOCOL_VERSION) {
            result = MAMR_ACK_BAD_VERSION;
        } else if (in->u.hello.period_us == 0 || in->u.hello.period_us > MAMR_MAX_PERIOD_US
                   || in->u.hello.lead_us >= in->u.hello.period_us) {
            result = MAMR_ACK_BAD_PERIOD;
        } else if (in->u.hello.watchdog_us > MAMR_MAX_WATCHDOG_US) {
            result = MAMR_ACK_BAD_WATCHDOG;
        } else {
            result = MAMR_ACK_OK;
            d->armed = 1;
            d->latched = 0;
            d->watchdog_tripped = 0;
            d->commanded = 0;
            d->period_us = in->u.hello.period_us;
            if (in->u.hello.watchdog_us) {
                d->watchdog_us = in->u.hello.watchdog_us;
            } else {
                uint32_t periods = MAMR_DEFAULT_WATCHDOG_PERIODS * in->u.hello.period_us;
                d->watchdog_us = periods > MAMR_DEFAULT_WATCHDOG_US ? periods : MAMR_DEFAULT_WATCHDOG_US;
            }
            d->lead_us = in->u.hello.lead_us;
            drive(d);
        }
        m.type = MAMR_HELLO_ACK;
        m.u.hello_ack.version = MAMR_PROTOCOL_VERSION;
        m.u.hello_ack.result = result;
        m.u.hello_ack.capabilities = d->hw->capabilities;
        m.u.hello_ack.watchdog_us = d->watchdog_us;
        send(d, &m, now_us);
        if (result == MAMR_ACK_OK) {
            telemetry(d, now_us);
            d->next_tlm_us = now_us + d->period_us - d->lead_us;
        }
        break;
    }
    case MAMR_COMMAND:
        if (!d->armed || d->latched || !mamr_command_valid(in)) {
            d->counters[MAMR_C_REJECTED]++;
            telemetry(d, now_us);
            return;
        }
        if (d->commanded && (int16_t)(uint16_t)(in->seq - d->last_seq) < 0) {
            d->counters[MAMR_C_STALE]++;
            return;
        }
        d->force = in->u.command.F_d;
        d->brakes = in->u.command.brakes;
        d->last_seq = in->seq;
        d->last_cmd_us = now_us;
        {
            int first = !d->commanded;
            d->commanded = 1;
            drive(d);
            telemetry(d, now_us);
            align(d, now_us, first);
        }
        break;
    case MAMR_SET_POSE:
        if (isfinite(in->u.set_pose.x) && isfinite(in->u.set_pose.y) && isfinite(in->u.set_pose.theta))
            d->hw->set_pose(d->hw->ctx, in->u.set_pose.x, in->u.set_pose.y, in->u.set_pose.theta);
        telemetry(d, now_us);
        break;
    case MAMR_SAFE:
        latch(d, 0);
        telemetry(d, now_us);
        break;
    case MAMR_GET_COUNTERS:
        m.type = MAMR_COUNTERS;
        memcpy(m.u.counters.v, d->counters, sizeof d->counters);
        send(d, &m, now_us);
        break;
    default:
        break;
    }
}

void mamr_dev_rx(mamr_device *d, uint8_t byte, uint32_t now_us)
{
    mamr_msg m;
    int got = mamr_decoder_feed(&d->decoder, byte, &m);
    d->counters[MAMR_C_RX_OK] = d->decoder.rx_ok;
    d->counters[MAMR_C_CRC] = d->decoder.crc_errors;
    d->counters[MAMR_C_FRAMING] = d->decoder.framing_errors;
    d->counters[MAMR_C_INVALID] = d->decoder.invalid;
    d->counters[MAMR_C_OVERRUNS] = d->decoder.overruns;
    if (got)
        handle(d, &m, now_us);
}

void mamr_dev_poll(mamr_device *d, uint32_t now_us)
{
    if (d->armed && !d->latched && d->commanded && after(now_us, d->last_cmd_us + d->watchdog_us + 1)) {
        latch(d, 1);
        telemetry(d, now_us);
    } else if (d->armed && d->period_us && after(now_us, d->next_tlm_us)) {
        sample(d, now_us);
    }
}
