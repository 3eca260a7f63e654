/* The HAL frame codec on the generated dialect headers (python -m dialect.generate --c). */
#ifndef US_HAL_CODEC_H
#define US_HAL_CODEC_H

#include <stddef.h>
#include <stdint.h>

#include "actuators.h"

#define HAL_VERSION 1u
#define HAL_BURST_MAX 200u /* HIL_SENSOR + DISTANCE_SENSOR + US_HAL_FRAME, MAVLink 2 */

typedef struct {
    uint64_t t_us;
    uint32_t frame;
    float gyro_radps[3], accel_mps2[3];
    int has_mag;
    float mag_gauss[3];
    float sonar_m; /* < 0: no echo in this frame */
    float rotor_radps[2];
    int has_battery;
    float battery_v, battery_a;
} hal_sensor_frame_t;

typedef struct {
    uint64_t t_us;
    actuator_command_t command;
} hal_actuator_frame_t;

typedef struct {
    uint8_t sysid, compid, chan;
    uint8_t seq;
    uint32_t rx_ok, rx_rejected; /* parsed messages, and bad CRCs / malformed ones */
} hal_codec_t;

void hal_codec_init(hal_codec_t *c, uint8_t sysid, uint8_t compid, uint8_t chan);
/* The burst for one sensor frame into out (at least HAL_BURST_MAX bytes); returns its length. */
size_t hal_encode_sensor_frame(hal_codec_t *c, const hal_sensor_frame_t *f, uint8_t *out);
/* One byte in; 1 and *out when it completed a HIL_ACTUATOR_CONTROLS. */
int hal_parse_actuator_byte(hal_codec_t *c, uint8_t byte, hal_actuator_frame_t *out);
/* The encoder of the other direction, for the host tests (the autopilot's side). */
size_t hal_encode_actuator_frame(hal_codec_t *c, const hal_actuator_frame_t *f, uint8_t *out);

#endif
