/* The portable MCU core: the sampling schedule, the HAL frame codec, actuators and watchdog.
 *
 * The board calls mcu_frame() once per IMU sample (the frame clock, 100 Hz on the vehicle) and
 * mcu_uart_rx() with every byte from the autopilot. Per frame the core reads the IMU and the
 * rotor encoders, the magnetometer and the sonar when they have new data, the battery every
 * MCU_BATTERY_EVERY frames (its last reading goes in every frame), sends one HAL burst
 * (HIL_SENSOR, DISTANCE_SENSOR when the sonar had an echo, US_HAL_FRAME; see
 * dialect/ultraswarm.xml) and runs the watchdog over the outputs. An actuator frame
 * (HIL_ACTUATOR_CONTROLS) is accepted only when its time_usec is that of the last burst sent.
 */
#ifndef US_MCU_H
#define US_MCU_H

#include <stdint.h>

#include "actuators.h"
#include "board.h"
#include "hal_codec.h"

#define MCU_BATTERY_EVERY 10u /* 10 Hz at 100 Hz frames */

typedef struct {
    uint8_t sysid;
    actuator_limits_t limits;
} mcu_config_t;

typedef struct {
    mcu_config_t config;
    hal_codec_t codec;
    actuators_t actuators;
    uint32_t frame;
    uint64_t frame_t_us;   /* time of the last burst sent */
    int frame_answered;    /* its actuator frame arrived */
    uint64_t answered_t_us;
    float battery_v, battery_a;
    hal_sensor_frame_t last_sent;
    uint32_t frames_sent;
    uint32_t stale_answers; /* actuator frames for an older burst, ignored */
} mcu_t;

void mcu_init(mcu_t *m, const mcu_config_t *config);
/* One frame: sample, send the burst, update the outputs. Returns the output state. */
output_state_t mcu_frame(mcu_t *m);
/* Send the last burst again (the simulator's resend when a frame went unanswered). */
void mcu_resend(mcu_t *m);
/* Outputs at the board's time without a new frame (the watchdog between frames). */
output_state_t mcu_update_outputs(mcu_t *m);
/* One byte from the autopilot. Returns 1 when it completed an accepted actuator frame. */
int mcu_uart_rx(mcu_t *m, uint8_t byte);

#endif
