#include "sensors.h"

float sensors_gyro_radps(int16_t counts) { return (float)counts / MCU_GYRO_LSB_PER_RADPS; }

float sensors_accel_mps2(int16_t counts) { return (float)counts / MCU_ACCEL_LSB_PER_MPS2; }

float sensors_mag_gauss(int16_t counts) { return (float)counts / MCU_MAG_LSB_PER_GAUSS; }

float sensors_sonar_m(uint16_t echo_us)
{
    return echo_us == 0 ? -1.0f : (float)echo_us / MCU_SONAR_US_PER_M;
}

float sensors_battery_v(uint16_t adc)
{
    return (float)adc * (MCU_ADC_VREF_V / MCU_ADC_FULL_SCALE) * MCU_BATTERY_DIVIDER;
}

float sensors_battery_a(uint16_t adc)
{
    return (float)adc * (MCU_ADC_VREF_V / MCU_ADC_FULL_SCALE) / MCU_CURRENT_V_PER_A;
}

float sensors_rotor_radps(uint32_t period_us)
{
    if (period_us == 0 || period_us >= MCU_ENCODER_TIMEOUT_US)
        return 0.0f;
    return 6.283185307f * 1e6f / (float)period_us;
}
