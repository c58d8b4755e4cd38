/* MAMR link protocol core: CRC-16/CCITT-FALSE, COBS, message packing, stream decoder.
 * Portable C99, no allocation; the same code runs on the Arduino and in the gcc tests.
 * Python twin: mamr_cosim/hil/protocol.py; shared vectors: firmware/test/vectors.txt. */
#ifndef MAMR_PROTOCOL_H
#define MAMR_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define MAMR_PROTOCOL_VERSION 1
#define MAMR_HEADER_SIZE 7      /* type u8, seq u16, timestamp u32 */
#define MAMR_CRC_SIZE 2
#define MAMR_MAX_PAYLOAD 32
#define MAMR_MAX_FRAME 64       /* longest encoded frame a decoder accepts, without the delimiter */
#define MAMR_MAX_WIRE (MAMR_MAX_FRAME + 1)

enum mamr_type {
    MAMR_HELLO = 0x01, MAMR_COMMAND = 0x02, MAMR_SET_POSE = 0x03, MAMR_SAFE = 0x04,
    MAMR_GET_COUNTERS = 0x05,
    MAMR_BOOT = 0x80, MAMR_HELLO_ACK = 0x81, MAMR_TELEMETRY = 0x82, MAMR_COUNTERS = 0x85
};

#define MAMR_BRAKE_1 0x01
#define MAMR_BRAKE_2 0x02
#define MAMR_ST_ARMED 0x01
#define MAMR_ST_SAFE 0x02
#define MAMR_ST_WATCHDOG 0x04
#define MAMR_ST_BRAKE_1 0x08
#define MAMR_ST_BRAKE_2 0x10
#define MAMR_ST_WHEEL_SPEEDS 0x20
#define MAMR_ST_POSE_VALID 0x40
#define MAMR_ST_COMMANDED 0x80
#define MAMR_ACK_OK 0
#define MAMR_ACK_BAD_VERSION 1
#define MAMR_ACK_BAD_PERIOD 2    /* period 0 or above MAMR_MAX_PERIOD_US, or lead >= period */
#define MAMR_ACK_BAD_WATCHDOG 3  /* watchdog above MAMR_MAX_WATCHDOG_US */
/* longest communication period a HELLO may announce [us] (1 s) */
#define MAMR_MAX_PERIOD_US 1000000UL
/* longest watchdog timeout a HELLO may ask for [us] (10 s) */
#define MAMR_MAX_WATCHDOG_US 10000000UL
/* the watchdog when HELLO asks for 0: MAMR_DEFAULT_WATCHDOG_US, or MAMR_DEFAULT_WATCHDOG_PERIODS
 * periods if longer (at most 3 s); why 150 ms: docs/protocol.md. Same numbers as protocol.py. */
#define MAMR_DEFAULT_WATCHDOG_US 150000UL
#define MAMR_DEFAULT_WATCHDOG_PERIODS 3UL
#define MAMR_CAP_WHEEL_SPEEDS 0x01
#define MAMR_CAP_POSE 0x02

typedef struct {
    uint8_t type;
    uint16_t seq;
    uint32_t timestamp;
    union {
        struct { uint8_t version; uint32_t period_us, watchdog_us, lead_us; } hello;
        struct { float F_d; uint8_t brakes; } command;
        struct { float x, y, theta; } set_pose;
        struct { uint8_t version, capabilities; } boot;
        struct { uint8_t version, result, capabilities; uint32_t watchdog_us; } hello_ack;
        struct { float x, y, theta, wheel_speed_1, wheel_speed_2; uint8_t status; uint16_t last_seq; } telemetry;
        struct { uint32_t v[8]; } counters;  /* rx_ok, crc_errors, framing_errors, invalid, overruns,
                                                 stale_commands, rejected_commands, watchdog_trips */
    } u;
} mamr_msg;

enum mamr_result { MAMR_OK = 0, MAMR_E_FRAMING = -1, MAMR_E_CRC = -2, MAMR_E_INVALID = -3 };

uint16_t mamr_crc16(const uint8_t *data, size_t n, uint16_t crc);
size_t mamr_cobs_encode(const uint8_t *in, size_t n, uint8_t *out);
/* returns the decoded length, or -1 on broken framing */
int mamr_cobs_decode(const uint8_t *in, size_t n, uint8_t *out);
/* payload size of a message type, -1 if unknown */
int mamr_payload_size(uint8_t type);
/* header + payload + crc into out (>= MAMR_HEADER_SIZE + MAMR_MAX_PAYLOAD + MAMR_CRC_SIZE); returns length */
size_t mamr_pack(const mamr_msg *m, uint8_t *out);
int mamr_unpack(const uint8_t *body, size_t n, mamr_msg *m);
/* COBS frame plus the zero delimiter into out (>= MAMR_MAX_WIRE); returns length */
size_t mamr_encode(const mamr_msg *m, uint8_t *out);
int mamr_command_valid(const mamr_msg *m);

/* streaming decoder: never fails, counts what it drops, resynchronises at the next zero byte */
typedef struct {
    uint8_t buf[MAMR_MAX_FRAME];
    size_t len;
    uint8_t overrun;
    uint32_t rx_ok, crc_errors, framing_errors, invalid, overruns;
} mamr_decoder;

void mamr_decoder_init(mamr_decoder *d);
/* feed one byte; returns 1 and fills *m when it completes a valid frame */
int mamr_decoder_feed(mamr_decoder *d, uint8_t byte, mamr_msg *m);

#ifdef __cplusplus
}
#endif
#endif
