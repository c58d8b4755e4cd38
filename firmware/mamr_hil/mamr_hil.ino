// MAMR hardware-in-the-loop firmware (Arduino Uno + Cytron 10A motor driver shield + two solenoid brakes).
//
// The host (mamr-cosim run --plant /dev/ttyACM0) sends COMMAND frames with the absolute drive force and
// brake state; this sketch applies them and answers with TELEMETRY.  The protocol core and the device logic
// (handshake, watchdog fail-safe) are the portable C files next to this sketch, unit-tested on the host
// with gcc against the Python implementation (firmware/test).  See docs/protocol.md.
//
// Fail-safe: no valid command within the watchdog timeout (default three communication periods) means
// motor off and both brakes on, latched until the host repeats the HELLO handshake.  The pose comes from
// motion capture on the host (OptiTrack in the paper), so this build reports no pose (no CAP_POSE).

extern "C" {
#include "mamr_device.h"
}

// Cytron SHIELD-MD10 defaults (jumper-selectable): PWM on D10, DIR on D12.
const uint8_t PIN_MOTOR_PWM = 10;
const uint8_t PIN_MOTOR_DIR = 12;
// Solenoid brakes through logic-level MOSFETs.
const uint8_t PIN_BRAKE_1 = 7;   // left wheel
const uint8_t PIN_BRAKE_2 = 8;   // right wheel
// Pin level that puts a brake on: HIGH for the paper's solenoids (energised = braking).  For fail-safe
// normally-on brakes (spring-applied, released by current) set LOW, with a pull-down on each MOSFET gate:
// then an undriven pin (reset, bootloader, no power) means brake on.  See firmware/README.md.
const uint8_t BRAKE_ON = HIGH;
const uint8_t BRAKE_OFF = BRAKE_ON == HIGH ? LOW : HIGH;
const long BAUD = 250000;        // exact on a 16 MHz AVR
// Drive force at full PWM [N] (calibrate on the robot: stall force of the drive wheel).
const float F_FULL_PWM = 15.0f;

static uint8_t motor_dir = 0xFF;   // level on PIN_MOTOR_DIR (none yet)

static void actuate(void *, float force, int brake_1, int brake_2)
{
    float duty = force / F_FULL_PWM;
    if (duty > 1.0f) duty = 1.0f;
    if (duty < -1.0f) duty = -1.0f;
    uint8_t dir = duty >= 0.0f ? HIGH : LOW;
    if (dir != motor_dir) {
        // PWM off before DIR changes: flipping DIR under the old duty would drive the motor the other way
        // until the new duty is written (about 20 us, seen in simavr: firmware/pil, docs/firmware.md)
        analogWrite(PIN_MOTOR_PWM, 0);
        digitalWrite(PIN_MOTOR_DIR, dir);
        motor_dir = dir;
    }
    analogWrite(PIN_MOTOR_PWM, (int)(fabs(duty) * 255.0f + 0.5f));
    digitalWrite(PIN_BRAKE_1, brake_1 ? BRAKE_ON : BRAKE_OFF);
    digitalWrite(PIN_BRAKE_2, brake_2 ? BRAKE_ON : BRAKE_OFF);
}

static void sense(void *, float out[5])
{
    // no on-board odometry on the paper's robot: pose and wheel speeds come from the host's pose source
    for (int i = 0; i < 5; i++) out[i] = 0.0f;
}

static void set_pose(void *, float, float, float) {}

static void write_bytes(void *, const uint8_t *data, size_t n)
{
    Serial.write(data, n);
}

static mamr_hw hw = {actuate, sense, set_pose, write_bytes, 0, 0};
static mamr_device dev;

void setup()
{
    // Set the output levels before the pins become outputs: pinMode(OUTPUT) alone drives them LOW,
    // which with BRAKE_ON = HIGH is brake off.  On AVR, digitalWrite(HIGH) on an input latches HIGH (and
    // enables the pull-up), so pinMode(OUTPUT) then brings the brake pins up at BRAKE_ON with no glitch.
    // Before this (reset and bootloader, ~1-2 s after every port open) all pins are inputs: the wiring
    // decides what the brakes do then (firmware/README.md).
    digitalWrite(PIN_BRAKE_1, BRAKE_ON);
    digitalWrite(PIN_BRAKE_2, BRAKE_ON);
    digitalWrite(PIN_MOTOR_PWM, LOW);       // motor off
    digitalWrite(PIN_MOTOR_DIR, LOW);
    pinMode(PIN_BRAKE_1, OUTPUT);
    pinMode(PIN_BRAKE_2, OUTPUT);
    pinMode(PIN_MOTOR_PWM, OUTPUT);
    pinMode(PIN_MOTOR_DIR, OUTPUT);
    Serial.begin(BAUD);
    mamr_dev_boot(&dev, &hw, micros());   // safe outputs, then BOOT
}

void loop()
{
    // drain every received byte before the watchdog looks at the clock
    while (Serial.available() > 0)
        mamr_dev_rx(&dev, (uint8_t)Serial.read(), micros());
    mamr_dev_poll(&dev, micros());
}
