#include "hal_codec.h"

#include <string.h>

#include "ultraswarm/mavlink.h"

#define HIL_IMU_FIELDS 0x3Fu  /* x/y/z acc, x/y/z gyro */
#define HIL_MAG_FIELDS 0x1C0u /* x/y/z mag */
#define SONAR_MIN_CM 3u
#define SONAR_MAX_CM 600u

void hal_codec_init(hal_codec_t *c, uint8_t sysid, uint8_t compid, uint8_t chan)
{
    memset(c, 0, sizeof *c);
    c->sysid = sysid;
    c->compid = compid;
    c->chan = chan;
}

static size_t put(uint8_t *out, const mavlink_message_t *msg)
{
    return mavlink_msg_to_send_buffer(out, msg);
}

size_t hal_encode_sensor_frame(hal_codec_t *c, const hal_sensor_frame_t *f, uint8_t *out)
{
    mavlink_message_t msg;
    size_t n = 0;
    uint8_t sensors = US_HAL_SENSORS_IMU | US_HAL_SENSORS_ROTOR_SPEED;
    uint32_t fields = HIL_IMU_FIELDS;
    float mag[3] = {0.0f, 0.0f, 0.0f};
    if (f->has_mag) {
        memcpy(mag, f->mag_gauss, sizeof mag);
        fields |= HIL_MAG_FIELDS;
        sensors |= US_HAL_SENSORS_MAG;
    }
    mavlink_msg_hil_sensor_pack_chan(c->sysid, c->compid, c->chan, &msg, f->t_us, f->accel_mps2[0],
                                     f->accel_mps2[1], f->accel_mps2[2], f->gyro_radps[0],
                                     f->gyro_radps[1], f->gyro_radps[2], mag[0], mag[1], mag[2],
                                     0.0f, 0.0f, 0.0f, 0.0f, fields, 0);
    n += put(out + n, &msg);
    if (f->sonar_m >= 0.0f) {
        const float no_quaternion[4] = {0.0f, 0.0f, 0.0f, 0.0f};
        float cm = f->sonar_m * 100.0f + 0.5f;
        uint16_t range_cm = cm > 65535.0f ? 65535u : (uint16_t)cm;
        mavlink_msg_distance_sensor_pack_chan(
            c->sysid, c->compid, c->chan, &msg, (uint32_t)(f->t_us / 1000u), SONAR_MIN_CM,
            SONAR_MAX_CM, range_cm, MAV_DISTANCE_SENSOR_ULTRASOUND, 0, MAV_SENSOR_ROTATION_PITCH_270,
            0, 0.0f, 0.0f, no_quaternion, 0);
        n += put(out + n, &msg);
        sensors |= US_HAL_SENSORS_SONAR;
    }
    float volts = 0.0f, amps = 0.0f;
    if (f->has_battery) {
        volts = f->battery_v;
        amps = f->battery_a;
        sensors |= US_HAL_SENSORS_BATTERY;
    }
    mavlink_msg_us_hal_frame_pack_chan(c->sysid, c->compid, c->chan, &msg, f->t_us, f->frame,
                                       f->rotor_radps[0], f->rotor_radps[1], volts, amps, sensors,
                                       HAL_VERSION);
    n += put(out + n, &msg);
    return n;
}

int hal_parse_actuator_byte(hal_codec_t *c, uint8_t byte, hal_actuator_frame_t *out)
{
    mavlink_message_t msg;
    mavlink_status_t status;
    uint8_t result = mavlink_frame_char(c->chan, byte, &msg, &status);
    if (result == MAVLINK_FRAMING_BAD_CRC || result == MAVLINK_FRAMING_BAD_SIGNATURE) {
        c->rx_rejected++;
        return 0;
    }
    if (result != MAVLINK_FRAMING_OK)
        return 0;
    c->rx_ok++;
    if (msg.msgid != MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS)
        return 0;
    mavlink_hil_actuator_controls_t hac;
    mavlink_msg_hil_actuator_controls_decode(&msg, &hac);
    out->t_us = hac.time_usec;
    out->command.motor_upper = hac.controls[0];
    out->command.motor_lower = hac.controls[1];
    out->command.servo_roll = hac.controls[2];
    out->command.servo_pitch = hac.controls[3];
    out->command.armed = (hac.mode & MAV_MODE_FLAG_SAFETY_ARMED) != 0;
    return 1;
}

size_t hal_encode_actuator_frame(hal_codec_t *c, const hal_actuator_frame_t *f, uint8_t *out)
{
    mavlink_message_t msg;
    float controls[16] = {0};
    controls[0] = f->command.motor_upper;
    controls[1] = f->command.motor_lower;
    controls[2] = f->command.servo_roll;
    controls[3] = f->command.servo_pitch;
    mavlink_msg_hil_actuator_controls_pack_chan(
        c->sysid, 1, c->chan, &msg, f->t_us, controls,
        f->command.armed ? MAV_MODE_FLAG_SAFETY_ARMED : 0, HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP);
    return put(out, &msg);
}
