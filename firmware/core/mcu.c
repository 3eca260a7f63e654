#include "mcu.h"

#include <string.h>

#include "sensors.h"

#define MCU_COMPID 158u /* MAV_COMP_ID_PERIPHERAL: the MCU board on the HAL link */

void mcu_init(mcu_t *m, const mcu_config_t *config)
{
    memset(m, 0, sizeof *m);
    m->config = *config;
    hal_codec_init(&m->codec, config->sysid, MCU_COMPID, 0);
    actuators_init(&m->actuators, &config->limits);
}

static void send_burst(mcu_t *m)
{
    uint8_t burst[HAL_BURST_MAX];
    size_t len = hal_encode_sensor_frame(&m->codec, &m->last_sent, burst);
    size_t done = 0;
    while (done < len) {
        size_t n = board_uart_write(burst + done, len - done);
        if (n == 0)
            break; /* the UART is full: the frame is lost, the next one follows */
        done += n;
    }
}

output_state_t mcu_frame(mcu_t *m)
{
    hal_sensor_frame_t *f = &m->last_sent;
    board_imu_t imu;
    board_mag_t mag;
    uint16_t echo_us;
    memset(f, 0, sizeof *f);
    f->t_us = board_time_us();
    f->frame = ++m->frame;
    board_imu_read(&imu);
    for (int i = 0; i < 3; i++) {
        f->gyro_radps[i] = sensors_gyro_radps(imu.gyro[i]);
        f->accel_mps2[i] = sensors_accel_mps2(imu.accel[i]);
    }
    if (board_mag_read(&mag)) {
        f->has_mag = 1;
        for (int i = 0; i < 3; i++)
            f->mag_gauss[i] = sensors_mag_gauss(mag.field[i]);
    }
    f->sonar_m = board_sonar_read(&echo_us) ? sensors_sonar_m(echo_us) : -1.0f;
    for (int r = 0; r < BOARD_ROTORS; r++)
        f->rotor_radps[r] = sensors_rotor_radps(board_encoder_period_us(r));
    if ((m->frame - 1u) % MCU_BATTERY_EVERY == 0u) {
        m->battery_v = sensors_battery_v(board_adc_read(BOARD_ADC_BATTERY_V));
        m->battery_a = sensors_battery_a(board_adc_read(BOARD_ADC_BATTERY_I));
    }
    f->has_battery = 1;
    f->battery_v = m->battery_v;
    f->battery_a = m->battery_a;
    m->frame_t_us = f->t_us;
    m->frame_answered = 0;
    send_burst(m);
    m->frames_sent++;
    return actuators_update(&m->actuators, f->t_us);
}

void mcu_resend(mcu_t *m)
{
    if (m->frames_sent > 0)
        send_burst(m);
}

output_state_t mcu_update_outputs(mcu_t *m)
{
    return actuators_update(&m->actuators, board_time_us());
}

int mcu_uart_rx(mcu_t *m, uint8_t byte)
{
    hal_actuator_frame_t act;
    if (!hal_parse_actuator_byte(&m->codec, byte, &act))
        return 0;
    if (m->frames_sent == 0 || act.t_us != m->frame_t_us) {
        m->stale_answers++;
        return 0;
    }
    uint64_t now = board_time_us();
    actuators_command(&m->actuators, &act.command, now);
    actuators_update(&m->actuators, now);
    m->frame_answered = 1;
    m->answered_t_us = act.t_us;
    return 1;
}
