/* Actuator outputs: commands -> PWM pulses within limits, and the link watchdog.
 *
 * Watchdog (firmware time, checked every frame): an armed vehicle whose last accepted actuator
 * frame is older than MCU_WATCHDOG_HOLD_US holds a safe output (servos centred, motors at the
 * last command: a flybarred coaxial helicopter with centred cyclic stays about level); older than
 * MCU_WATCHDOG_CUT_US the motors are cut. The next accepted actuator frame restores normal output
 * (the link came back). Each acts at the first frame past its limit: within one frame period.
 */
#ifndef US_ACTUATORS_H
#define US_ACTUATORS_H

#include <stdint.h>

#include "board.h"

#define MCU_WATCHDOG_HOLD_US 100000u
#define MCU_WATCHDOG_CUT_US 500000u

#define MCU_PWM_MIN_US 1000u
#define MCU_PWM_MAX_US 2000u
#define MCU_PWM_CENTRE_US 1500u

typedef enum { OUTPUT_DISARMED = 0, OUTPUT_NORMAL = 1, OUTPUT_HOLD = 2, OUTPUT_CUT = 3 } output_state_t;

typedef struct {
    uint16_t min_us[BOARD_PWM_CHANNELS]; /* travel limits per channel */
    uint16_t max_us[BOARD_PWM_CHANNELS];
} actuator_limits_t;

typedef struct {
    float motor_upper, motor_lower; /* 0..1 */
    float servo_roll, servo_pitch;  /* -1..1 */
    int armed;
} actuator_command_t;

typedef struct {
    actuator_limits_t limits;
    actuator_command_t last;        /* the last accepted command */
    uint64_t last_accepted_us;      /* when it was accepted */
    int have_command;
    output_state_t state;
    uint16_t pulse_us[BOARD_PWM_CHANNELS];
} actuators_t;

void actuators_init(actuators_t *a, const actuator_limits_t *limits);
/* The default limits: full ESC range, full servo travel. */
actuator_limits_t actuators_default_limits(void);
/* A command from the autopilot, accepted at now_us. */
void actuators_command(actuators_t *a, const actuator_command_t *cmd, uint64_t now_us);
/* Apply the watchdog at now_us and write the PWM outputs; returns the output state. */
output_state_t actuators_update(actuators_t *a, uint64_t now_us);
/* One channel's pulse for a command value (motors 0..1, servos -1..1), within its limits;
 * NaN gives the safe pulse (motor off, servo centred). */
uint16_t actuators_pulse(const actuator_limits_t *limits, int channel, float value);

#endif
