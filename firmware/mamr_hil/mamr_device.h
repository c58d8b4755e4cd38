/* MAMR device logic: handshake, commands, telemetry schedule, fail-safe watchdog.
 * Python twin: mamr_cosim/hil/device.py (DeviceCore); both run firmware/test/vectors.txt. */
#ifndef MAMR_DEVICE_H
#define MAMR_DEVICE_H

#include "mamr_protocol.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    void (*actuate)(void *ctx, float force, int brake_1, int brake_2);
    void (*sense)(void *ctx, float out[5]);   /* x, y, theta, wheel_speed_1, wheel_speed_2 */
    void (*set_pose)(void *ctx, float x, float y, float theta);
    void (*write)(void *ctx, const uint8_t *data, size_t n);
    void *ctx;
    uint8_t capabilities;
} mamr_hw;

enum { MAMR_C_RX_OK, MAMR_C_CRC, MAMR_C_FRAMING, MAMR_C_INVALID, MAMR_C_OVERRUNS, MAMR_C_STALE,
       MAMR_C_REJECTED, MAMR_C_WATCHDOG, MAMR_N_COUNTERS };

typedef struct {
    const mamr_hw *hw;
    mamr_decoder decoder;
    uint32_t counters[MAMR_N_COUNTERS];
    uint8_t armed, latched, watchdog_tripped, commanded;
    uint32_t period_us, watchdog_us, lead_us, last_cmd_us, next_tlm_us;
    uint16_t last_seq, tx_seq;
    float force;
    uint8_t brakes;
} mamr_device;

/* power-on: unarmed, safe outputs (motor off, both brakes on), sends BOOT */
void mamr_dev_boot(mamr_device *d, const mamr_hw *hw, uint32_t now_us);
/* one received byte at now_us */
void mamr_dev_rx(mamr_device *d, uint8_t byte, uint32_t now_us);
/* watchdog and telemetry schedule; call every loop, after all received bytes are fed */
void mamr_dev_poll(mamr_device *d, uint32_t now_us);
uint8_t mamr_dev_status(const mamr_device *d);
/* what the device drives now */
void mamr_dev_outputs(const mamr_device *d, float *force, int *brake_1, int *brake_2);

#ifdef __cplusplus
}
#endif
#endif
