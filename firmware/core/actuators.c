#include "actuators.h"

static uint16_t clamp_u16(float x, uint16_t lo, uint16_t hi)
{
    if (x < (float)lo)
        return lo;
    if (x > (float)hi)
        return hi;
    return (uint16_t)(x + 0.5f);
}

static int is_motor(int channel)
{
    return channel == BOARD_PWM_MOTOR_UPPER || channel == BOARD_PWM_MOTOR_LOWER;
}

actuator_limits_t actuators_default_limits(void)
{
    actuator_limits_t l;
    for (int ch = 0; ch < BOARD_PWM_CHANNELS; ch++) {
        l.min_us[ch] = MCU_PWM_MIN_US;
        l.max_us[ch] = MCU_PWM_MAX_US;
    }
    return l;
}

uint16_t actuators_pulse(const actuator_limits_t *limits, int channel, float value)
{
    uint16_t lo = limits->min_us[channel], hi = limits->max_us[channel];
    if (value != value) /* NaN */
        return is_motor(channel) ? lo : clamp_u16((float)MCU_PWM_CENTRE_US, lo, hi);
    float us = is_motor(channel) ? (float)MCU_PWM_MIN_US + value * (float)(MCU_PWM_MAX_US - MCU_PWM_MIN_US)
                                 : (float)MCU_PWM_CENTRE_US + value * (float)(MCU_PWM_MAX_US - MCU_PWM_CENTRE_US);
    return clamp_u16(us, lo, hi);
}

void actuators_init(actuators_t *a, const actuator_limits_t *limits)
{
    a->limits = *limits;
    a->last = (actuator_command_t){0.0f, 0.0f, 0.0f, 0.0f, 0};
    a->last_accepted_us = 0;
    a->have_command = 0;
    a->state = OUTPUT_DISARMED;
    for (int ch = 0; ch < BOARD_PWM_CHANNELS; ch++)
        a->pulse_us[ch] = actuators_pulse(&a->limits, ch, 0.0f);
}

void actuators_command(actuators_t *a, const actuator_command_t *cmd, uint64_t now_us)
{
    a->last = *cmd;
    a->last_accepted_us = now_us;
    a->have_command = 1;
}

output_state_t actuators_update(actuators_t *a, uint64_t now_us)
{
    const actuator_command_t *c = &a->last;
    float value[BOARD_PWM_CHANNELS] = {c->motor_upper, c->motor_lower, c->servo_roll, c->servo_pitch};
    uint64_t age = now_us - a->last_accepted_us;
    if (!a->have_command || !c->armed)
        a->state = OUTPUT_DISARMED;
    else if (age > MCU_WATCHDOG_CUT_US)
        a->state = OUTPUT_CUT;
    else if (age > MCU_WATCHDOG_HOLD_US)
        a->state = OUTPUT_HOLD;
    else
        a->state = OUTPUT_NORMAL;
    for (int ch = 0; ch < BOARD_PWM_CHANNELS; ch++) {
        float v = value[ch];
        if (a->state == OUTPUT_DISARMED || a->state == OUTPUT_CUT)
            v = 0.0f; /* motors off, servos centred */
        else if (a->state == OUTPUT_HOLD && !is_motor(ch))
            v = 0.0f; /* centred cyclic, motors keep the last command */
        a->pulse_us[ch] = actuators_pulse(&a->limits, ch, v);
        board_pwm_write(ch, a->pulse_us[ch]);
    }
    return a->state;
}
