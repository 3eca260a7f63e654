/* Raw board readings -> SI units, and the sampling schedule's constants. */
#ifndef US_SENSORS_H
#define US_SENSORS_H

#include <stdint.h>

#include "board.h"

/* MPU-6000 at +-1000 deg/s and +-8 g; HMC5883L at gain 1090 LSB/gauss. */
#define MCU_GYRO_LSB_PER_RADPS (32.8f * 57.29577951f)
#define MCU_ACCEL_LSB_PER_MPS2 (4096.0f / 9.80665f)
#define MCU_MAG_LSB_PER_GAUSS 1090.0f
/* Sonar: the echo's round trip at 343 m/s. */
#define MCU_SONAR_US_PER_M 5830.9f
/* Battery: 12-bit ADC on 3.3 V; voltage (a 2S pack, up to 8.4 V) through a 1:4 divider, current through a 0.2 V/A
 * shunt amplifier. */
#define MCU_ADC_FULL_SCALE 4095.0f
#define MCU_ADC_VREF_V 3.3f
#define MCU_BATTERY_DIVIDER 4.0f
#define MCU_CURRENT_V_PER_A 0.2f
/* Encoders: one pulse per rotor revolution; no pulse for this long means stopped. */
#define MCU_ENCODER_TIMEOUT_US 200000u

float sensors_gyro_radps(int16_t counts);
float sensors_accel_mps2(int16_t counts);
float sensors_mag_gauss(int16_t counts);
/* Slant range in metres from an echo width (0: no echo, returns a negative number). */
float sensors_sonar_m(uint16_t echo_us);
float sensors_battery_v(uint16_t adc);
float sensors_battery_a(uint16_t adc);
/* Rotor speed in rad/s from the period of one revolution (0: stopped). */
float sensors_rotor_radps(uint32_t period_us);

#endif
