/* The portable core's tests on the host, against a test board (no hardware, no pty). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "mcu.h"
#include "sensors.h"

static struct {
    uint64_t t_us;
    board_imu_t imu;
    int mag_new, sonar_new;
    uint16_t echo_us, adc[2];
    uint32_t period[2];
    uint16_t pwm[BOARD_PWM_CHANNELS];
    uint8_t uart[4096];
    size_t uart_len;
    unsigned adc_reads;
} tb;

uint64_t board_time_us(void) { return tb.t_us; }
void board_imu_read(board_imu_t *out) { *out = tb.imu; }
int board_mag_read(board_mag_t *out)
{
    if (!tb.mag_new) return 0;
    out->field[0] = 218; out->field[1] = 0; out->field[2] = 436;
    tb.mag_new = 0;
    return 1;
}
int board_sonar_read(uint16_t *echo_us)
{
    if (!tb.sonar_new) return 0;
    *echo_us = tb.echo_us;
    tb.sonar_new = 0;
    return 1;
}
uint16_t board_adc_read(int channel) { tb.adc_reads++; return tb.adc[channel]; }
uint32_t board_encoder_period_us(int rotor) { return tb.period[rotor]; }
void board_pwm_write(int channel, uint16_t pulse_us) { tb.pwm[channel] = pulse_us; }
size_t board_uart_write(const uint8_t *data, size_t len)
{
    if (tb.uart_len + len > sizeof tb.uart) return 0;
    memcpy(tb.uart + tb.uart_len, data, len);
    tb.uart_len += len;
    return len;
}

static int failures;
#define CHECK(cond) do { if (!(cond)) { failures++; printf("FAIL %s:%d %s\n", __FILE__, __LINE__, #cond); } } while (0)
#define NEAR(a, b, tol) CHECK(fabs((double)(a) - (double)(b)) <= (tol))

/* The autopilot's answer for the frame at t_us, fed to the core byte by byte. */
static int answer(mcu_t *m, uint64_t t_us, float motor, float servo, int armed)
{
    hal_codec_t ap;
    hal_codec_init(&ap, m->config.sysid, 1, 1);
    hal_actuator_frame_t f = {t_us, {motor, motor, servo, -servo, armed}};
    uint8_t buf[HAL_BURST_MAX];
    size_t n = hal_encode_actuator_frame(&ap, &f, buf);
    int accepted = 0;
    for (size_t i = 0; i < n; i++) accepted += mcu_uart_rx(m, buf[i]);
    return accepted;
}

static void test_conversions(void)
{
    NEAR(sensors_gyro_radps((int16_t)1879), 1.0, 1e-3);
    NEAR(sensors_accel_mps2((int16_t)-4096), -9.80665, 1e-4);
    NEAR(sensors_mag_gauss((int16_t)545), 0.5, 1e-6);
    NEAR(sensors_sonar_m(5831), 1.0, 1e-4);
    CHECK(sensors_sonar_m(0) < 0.0f);
    NEAR(sensors_battery_v(2482), 8.0, 2e-3);
    NEAR(sensors_battery_a(620), 2.5, 5e-3);
    NEAR(sensors_rotor_radps(31416), 200.0, 1e-2);
    CHECK(sensors_rotor_radps(0) == 0.0f && sensors_rotor_radps(MCU_ENCODER_TIMEOUT_US) == 0.0f);
}

static void test_limits(void)
{
    actuator_limits_t l = actuators_default_limits();
    CHECK(actuators_pulse(&l, BOARD_PWM_MOTOR_UPPER, 0.5f) == 1500);
    CHECK(actuators_pulse(&l, BOARD_PWM_MOTOR_UPPER, 1.7f) == 2000);
    CHECK(actuators_pulse(&l, BOARD_PWM_MOTOR_LOWER, -0.2f) == 1000);
    CHECK(actuators_pulse(&l, BOARD_PWM_MOTOR_LOWER, NAN) == 1000);
    CHECK(actuators_pulse(&l, BOARD_PWM_SERVO_ROLL, -1.0f) == 1000);
    CHECK(actuators_pulse(&l, BOARD_PWM_SERVO_PITCH, NAN) == 1500);
    l.min_us[BOARD_PWM_SERVO_ROLL] = 1200;
    l.max_us[BOARD_PWM_SERVO_ROLL] = 1800;
    CHECK(actuators_pulse(&l, BOARD_PWM_SERVO_ROLL, 1.0f) == 1800);
    CHECK(actuators_pulse(&l, BOARD_PWM_SERVO_ROLL, -1.0f) == 1200);
}

static void test_frames_schedule_and_watchdog(void)
{
    mcu_t m;
    mcu_config_t cfg = {.sysid = 3, .limits = actuators_default_limits()};
    mcu_init(&m, &cfg);
    tb.adc[BOARD_ADC_BATTERY_V] = 2482;
    tb.adc[BOARD_ADC_BATTERY_I] = 620;
    tb.imu.accel[2] = -4096;
    tb.period[0] = tb.period[1] = 31416;
    tb.adc_reads = 0;
    /* 30 frames at 100 Hz, each answered: normal output, battery read at 10 Hz */
    for (int k = 1; k <= 30; k++) {
        tb.t_us = 10000u * (uint64_t)k;
        tb.uart_len = 0;
        tb.mag_new = (k % 2) == 0;
        tb.sonar_new = (k % 5) == 0;
        tb.echo_us = 8746; /* 1.5 m */
        mcu_frame(&m);
        CHECK(tb.uart_len > 0 && tb.uart_len <= HAL_BURST_MAX);
        CHECK(answer(&m, tb.t_us, 0.6f, 0.2f, 1) == 1);
        CHECK(m.actuators.state == OUTPUT_NORMAL);
    }
    CHECK(tb.adc_reads == 2 * 3); /* frames 1, 11, 21: two channels each */
    CHECK(tb.pwm[BOARD_PWM_MOTOR_UPPER] == 1600 && tb.pwm[BOARD_PWM_SERVO_ROLL] == 1600);
    CHECK(tb.pwm[BOARD_PWM_SERVO_PITCH] == 1400);
    NEAR(m.battery_v, 8.0, 2e-3);
    /* An answer for an older frame is stale, a corrupted one is rejected */
    CHECK(answer(&m, tb.t_us - 10000u, 0.1f, 0.0f, 1) == 0 && m.stale_answers == 1);
    {
        hal_codec_t ap;
        hal_codec_init(&ap, 3, 1, 1);
        hal_actuator_frame_t f = {tb.t_us, {0.1f, 0.1f, 0.0f, 0.0f, 1}};
        uint8_t buf[HAL_BURST_MAX];
        size_t n = hal_encode_actuator_frame(&ap, &f, buf);
        buf[n / 2] ^= 0x04;
        int accepted = 0;
        for (size_t i = 0; i < n; i++) accepted += mcu_uart_rx(&m, buf[i]);
        CHECK(accepted == 0 && m.codec.rx_rejected == 1);
        CHECK(tb.pwm[BOARD_PWM_MOTOR_UPPER] == 1600);
    }
    /* The autopilot stops answering: hold after 100 ms, cut after 500 ms (one frame late at most) */
    uint64_t last = tb.t_us, hold_at = 0, cut_at = 0;
    for (int k = 31; k <= 100; k++) {
        tb.t_us = 10000u * (uint64_t)k;
        output_state_t s = mcu_frame(&m);
        if (s == OUTPUT_HOLD && !hold_at) {
            hold_at = tb.t_us;
            CHECK(tb.pwm[BOARD_PWM_MOTOR_UPPER] == 1600 && tb.pwm[BOARD_PWM_SERVO_ROLL] == 1500);
        }
        if (s == OUTPUT_CUT && !cut_at) {
            cut_at = tb.t_us;
            CHECK(tb.pwm[BOARD_PWM_MOTOR_UPPER] == 1000 && tb.pwm[BOARD_PWM_MOTOR_LOWER] == 1000);
        }
    }
    CHECK(hold_at > last + MCU_WATCHDOG_HOLD_US && hold_at <= last + MCU_WATCHDOG_HOLD_US + 10000u);
    CHECK(cut_at > last + MCU_WATCHDOG_CUT_US && cut_at <= last + MCU_WATCHDOG_CUT_US + 10000u);
    /* Between frames too: the board's clock alone moves the watchdog */
    tb.t_us += 1000u;
    CHECK(mcu_update_outputs(&m) == OUTPUT_CUT);
    /* The link comes back: the next answered frame flies again */
    tb.t_us = 10000u * 101u;
    mcu_frame(&m);
    CHECK(answer(&m, tb.t_us, 0.55f, 0.0f, 1) == 1 && m.actuators.state == OUTPUT_NORMAL);
    CHECK(tb.pwm[BOARD_PWM_MOTOR_LOWER] == 1550);
    /* Disarmed: motors off, servos centred, whatever the commands */
    tb.t_us += 10000u;
    mcu_frame(&m);
    CHECK(answer(&m, tb.t_us, 0.9f, 0.5f, 0) == 1 && m.actuators.state == OUTPUT_DISARMED);
    CHECK(tb.pwm[BOARD_PWM_MOTOR_UPPER] == 1000 && tb.pwm[BOARD_PWM_SERVO_ROLL] == 1500);
}

int main(void)
{
    test_conversions();
    test_limits();
    test_frames_schedule_and_watchdog();
    printf("%s: %d failure(s)\n", failures ? "FAIL" : "ok", failures);
    return failures ? 1 : 0;
}
