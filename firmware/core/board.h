/* The thin board interface: everything the portable core needs from the hardware.
 *
 * Each board (boards/host for the SITL host build, boards/lpc2148 for the ARM7 board) implements
 * these functions; the core (core/mcu.c) never touches a register or a file descriptor. Raw
 * units, as the hardware gives them: the core converts to SI (core/sensors.c).
 */
#ifndef US_BOARD_H
#define US_BOARD_H

#include <stddef.h>
#include <stdint.h>

enum { BOARD_ROTOR_UPPER = 0, BOARD_ROTOR_LOWER = 1, BOARD_ROTORS = 2 };
enum { BOARD_ADC_BATTERY_V = 0, BOARD_ADC_BATTERY_I = 1 };
/* PWM channels: the two ESCs, then the two swashplate servos. */
enum { BOARD_PWM_MOTOR_UPPER = 0, BOARD_PWM_MOTOR_LOWER = 1, BOARD_PWM_SERVO_ROLL = 2,
       BOARD_PWM_SERVO_PITCH = 3, BOARD_PWM_CHANNELS = 4 };

typedef struct {
    int16_t gyro[3];  /* counts, FRD, MCU_GYRO_LSB_PER_RADPS */
    int16_t accel[3]; /* counts, FRD, MCU_ACCEL_LSB_PER_MPS2 (specific force) */
} board_imu_t;

typedef struct {
    int16_t field[3]; /* counts, FRD, MCU_MAG_LSB_PER_GAUSS */
} board_mag_t;

/* Microseconds since power-on (the frame timer; in SITL the simulator's clock). */
uint64_t board_time_us(void);
/* The IMU sample of this frame (the IMU's data-ready paces the frames). */
void board_imu_read(board_imu_t *out);
/* 1 and the sample when the magnetometer has a new one since the last call, else 0. */
int board_mag_read(board_mag_t *out);
/* 1 and the echo width in microseconds when a sonar ping completed since the last call (0 us:
 * no echo), else 0. */
int board_sonar_read(uint16_t *echo_us);
/* One 12-bit ADC conversion of a channel. */
uint16_t board_adc_read(int channel);
/* The last full revolution of a rotor in microseconds (one encoder pulse per turn); 0 when no
 * pulse came for MCU_ENCODER_TIMEOUT_US (stopped). */
uint32_t board_encoder_period_us(int rotor);
/* Set one PWM output's pulse width. */
void board_pwm_write(int channel, uint16_t pulse_us);
/* Queue bytes for the UART to the autopilot; returns how many were taken. */
size_t board_uart_write(const uint8_t *data, size_t len);

#endif
