/* The ARM7 board: an NXP LPC2148 (ARM7TDMI-S, 60 MHz PCLK) under the Gumstix.
 *
 * Wiring: UART0 (P0.0 TXD, P0.1 RXD) to the Gumstix at 921600 baud (nearest the divider gives:
 * 937500, 1.7 % fast, within a UART's tolerance); MPU-6000 on SPI0 (P0.4 SCK, P0.5 MISO, P0.6
 * MOSI, P0.20 chip select) with its data-ready on P0.15; HMC5883L on I2C0 (P0.2 SCL, P0.3 SDA),
 * data-ready on P0.16; sonar echo on CAP1.0 (P0.10); rotor encoder pulses on CAP1.2 (P0.17)
 * and CAP1.3 (P0.18); battery divider on AD0.1 (P0.28), current amplifier on AD0.2 (P0.29);
 * ESCs on PWM2 (P0.7) and PWM4 (P0.8), servos on PWM5 (P0.21) and PWM6 (P0.9). Timer 0 is the
 * microsecond clock. All polled: the main loop is short and the only deadline, the IMU's
 * data-ready, paces it.
 *
 * This file compiles and links for the board (make arm); it has not run on hardware here.
 */
#include <stdint.h>
#include <string.h>

#include "../../core/mcu.h"
#include "../../core/sensors.h"

#define REG(addr) (*(volatile uint32_t *)(addr))

/* System control, pins, GPIO */
#define PINSEL0 REG(0xE002C000)
#define PINSEL1 REG(0xE002C004)
#define IO0PIN REG(0xE0028000)
#define IO0SET REG(0xE0028004)
#define IO0DIR REG(0xE0028008)
#define IO0CLR REG(0xE002800C)
#define VPBDIV REG(0xE01FC100)
/* Timer 0: microseconds; Timer 1: captures */
#define T0TCR REG(0xE0004004)
#define T0TC REG(0xE0004008)
#define T0PR REG(0xE000400C)
#define T1IR REG(0xE0008000)
#define T1TCR REG(0xE0008004)
#define T1TC REG(0xE0008008)
#define T1PR REG(0xE000800C)
#define T1CCR REG(0xE0008028)
#define T1CR0 REG(0xE000802C)
#define T1CR2 REG(0xE0008034)
#define T1CR3 REG(0xE0008038)
/* UART0 */
#define U0RBR REG(0xE000C000)
#define U0THR REG(0xE000C000)
#define U0DLL REG(0xE000C000)
#define U0DLM REG(0xE000C004)
#define U0FCR REG(0xE000C008)
#define U0LCR REG(0xE000C00C)
#define U0LSR REG(0xE000C014)
/* SPI0 */
#define S0SPCR REG(0xE0020000)
#define S0SPSR REG(0xE0020004)
#define S0SPDR REG(0xE0020008)
#define S0SPCCR REG(0xE002000C)
/* I2C0 */
#define I2C0CONSET REG(0xE001C000)
#define I2C0STAT REG(0xE001C004)
#define I2C0DAT REG(0xE001C008)
#define I2C0SCLH REG(0xE001C010)
#define I2C0SCLL REG(0xE001C014)
#define I2C0CONCLR REG(0xE001C018)
/* ADC0 */
#define AD0CR REG(0xE0034000)
#define AD0GDR REG(0xE0034004)
/* PWM */
#define PWMTCR REG(0xE0014004)
#define PWMPR REG(0xE001400C)
#define PWMMR0 REG(0xE0014018)
#define PWMMR2 REG(0xE0014020)
#define PWMMR4 REG(0xE0014040)
#define PWMMR5 REG(0xE0014044)
#define PWMMR6 REG(0xE0014048)
#define PWMPCR REG(0xE001404C)
#define PWMLER REG(0xE0014050)

#define PCLK_HZ 60000000u
#define IMU_CS (1u << 20)
#define IMU_DRDY (1u << 15)
#define MAG_DRDY (1u << 16)
#define PWM_PERIOD_US 2500u /* 400 Hz: fast ESCs and digital servos */
#define UART_TX_READY (1u << 5)
#define UART_RX_READY (1u << 0)

static uint32_t clock_high, clock_last;
static uint32_t sonar_rise, encoder_last[BOARD_ROTORS], encoder_period[BOARD_ROTORS];
static uint32_t encoder_seen[BOARD_ROTORS];
static uint16_t sonar_width;
static int sonar_fresh, sonar_level_high;

uint64_t board_time_us(void)
{
    uint32_t now = T0TC;
    if (now < clock_last)
        clock_high++; /* 32-bit wrap every 71 minutes */
    clock_last = now;
    return ((uint64_t)clock_high << 32) | now;
}

static uint8_t spi_byte(uint8_t out)
{
    S0SPDR = out;
    while (!(S0SPSR & 0x80u))
        ;
    return (uint8_t)S0SPDR;
}

void board_imu_read(board_imu_t *out)
{
    uint8_t raw[14];
    IO0CLR = IMU_CS;
    spi_byte(0x3Bu | 0x80u); /* ACCEL_XOUT_H, read: accel, temperature, gyro */
    for (int i = 0; i < 14; i++)
        raw[i] = spi_byte(0);
    IO0SET = IMU_CS;
    /* The sensor is mounted x forward, y left, z up: FRD flips y and z. */
    int16_t v[7];
    for (int i = 0; i < 7; i++)
        v[i] = (int16_t)((raw[2 * i] << 8) | raw[2 * i + 1]);
    out->accel[0] = v[0];
    out->accel[1] = (int16_t)-v[1];
    out->accel[2] = (int16_t)-v[2];
    out->gyro[0] = v[4];
    out->gyro[1] = (int16_t)-v[5];
    out->gyro[2] = (int16_t)-v[6];
}

static int i2c_wait(uint32_t status)
{
    for (uint32_t n = 0; n < 100000u; n++) {
        if (I2C0CONSET & 0x08u) /* SI */
            return I2C0STAT == status;
    }
    return 0;
}

static int i2c_read(uint8_t addr, uint8_t reg, uint8_t *buf, int len)
{
    I2C0CONCLR = 0x2Cu;
    I2C0CONSET = 0x20u; /* START */
    if (!i2c_wait(0x08u)) goto fail;
    I2C0DAT = (uint32_t)(addr << 1);
    I2C0CONCLR = 0x28u;
    if (!i2c_wait(0x18u)) goto fail;
    I2C0DAT = reg;
    I2C0CONCLR = 0x08u;
    if (!i2c_wait(0x28u)) goto fail;
    I2C0CONSET = 0x20u; /* repeated START */
    I2C0CONCLR = 0x08u;
    if (!i2c_wait(0x10u)) goto fail;
    I2C0DAT = (uint32_t)((addr << 1) | 1u);
    I2C0CONCLR = 0x28u;
    if (!i2c_wait(0x40u)) goto fail;
    for (int i = 0; i < len; i++) {
        if (i < len - 1)
            I2C0CONSET = 0x04u; /* ACK */
        else
            I2C0CONCLR = 0x04u; /* NACK the last */
        I2C0CONCLR = 0x08u;
        if (!i2c_wait(i < len - 1 ? 0x50u : 0x58u)) goto fail;
        buf[i] = (uint8_t)I2C0DAT;
    }
    I2C0CONSET = 0x10u; /* STOP */
    I2C0CONCLR = 0x08u;
    return 1;
fail:
    I2C0CONSET = 0x10u;
    I2C0CONCLR = 0x08u;
    return 0;
}

int board_mag_read(board_mag_t *out)
{
    uint8_t raw[6];
    if (!(IO0PIN & MAG_DRDY) || !i2c_read(0x1Eu, 0x03u, raw, 6))
        return 0;
    /* HMC5883L order x, z, y; mounted x forward, y right, z down (FRD). */
    out->field[0] = (int16_t)((raw[0] << 8) | raw[1]);
    out->field[2] = (int16_t)((raw[2] << 8) | raw[3]);
    out->field[1] = (int16_t)((raw[4] << 8) | raw[5]);
    return 1;
}

static void poll_captures(void)
{
    uint32_t ir = T1IR;
    if (ir & 0x10u) { /* CR0: sonar echo edge */
        uint32_t t = T1CR0;
        if (!sonar_level_high) {
            sonar_rise = t;
        } else {
            uint32_t w = t - sonar_rise;
            sonar_width = w > 65535u ? 0u : (uint16_t)w;
            sonar_fresh = 1;
        }
        sonar_level_high = !sonar_level_high;
    }
    const uint32_t flag[BOARD_ROTORS] = {0x40u, 0x80u};
    const uint32_t value[BOARD_ROTORS] = {T1CR2, T1CR3};
    for (int r = 0; r < BOARD_ROTORS; r++) {
        if (ir & flag[r]) {
            encoder_period[r] = encoder_seen[r] ? value[r] - encoder_last[r] : 0u;
            encoder_last[r] = value[r];
            encoder_seen[r] = 1;
        }
    }
    T1IR = ir; /* clear what was handled */
}

int board_sonar_read(uint16_t *echo_us)
{
    poll_captures();
    if (!sonar_fresh)
        return 0;
    sonar_fresh = 0;
    *echo_us = sonar_width;
    return 1;
}

uint16_t board_adc_read(int channel)
{
    uint32_t pin = channel == BOARD_ADC_BATTERY_V ? 1u : 2u;
    AD0CR = (1u << pin) | (13u << 8) | (1u << 21) | (1u << 24); /* 4.3 MHz, start now */
    uint32_t r;
    do {
        r = AD0GDR;
    } while (!(r & 0x80000000u));
    return (uint16_t)(((r >> 6) & 0x3FFu) << 2); /* 10 bits on the 12-bit scale */
}

uint32_t board_encoder_period_us(int rotor)
{
    poll_captures();
    if (T1TC - encoder_last[rotor] > MCU_ENCODER_TIMEOUT_US)
        return 0;
    return encoder_period[rotor];
}

void board_pwm_write(int channel, uint16_t pulse_us)
{
    switch (channel) {
    case BOARD_PWM_MOTOR_UPPER: PWMMR2 = pulse_us; break;
    case BOARD_PWM_MOTOR_LOWER: PWMMR4 = pulse_us; break;
    case BOARD_PWM_SERVO_ROLL: PWMMR5 = pulse_us; break;
    default: PWMMR6 = pulse_us; break;
    }
    PWMLER = (1u << 2) | (1u << 4) | (1u << 5) | (1u << 6);
}

size_t board_uart_write(const uint8_t *data, size_t len)
{
    for (size_t i = 0; i < len; i++) {
        while (!(U0LSR & UART_TX_READY))
            ;
        U0THR = data[i];
    }
    return len;
}

static void board_init(void)
{
    VPBDIV = 1u; /* PCLK = CCLK = 60 MHz (PLL set by the startup code) */
    /* P0.0-P0.6 UART0, I2C0, SPI0; P0.7 PWM2, P0.8 PWM4, P0.9 PWM6, P0.10 CAP1.0 */
    PINSEL0 = (1u << 0) | (1u << 2) | (1u << 4) | (1u << 6) | (1u << 8) | (1u << 10) |
              (1u << 12) | (2u << 14) | (2u << 16) | (2u << 18) | (2u << 20);
    /* P0.17 CAP1.2, P0.18 CAP1.3, P0.21 PWM5, P0.28 AD0.1, P0.29 AD0.2 */
    PINSEL1 = (1u << 2) | (1u << 4) | (1u << 10) | (1u << 24) | (1u << 26);
    IO0DIR |= IMU_CS;
    IO0SET = IMU_CS;
    /* Timer 0: 1 MHz free-running; Timer 1: 1 MHz, captures on both sonar edges, encoder rises */
    T0PR = PCLK_HZ / 1000000u - 1u;
    T0TCR = 2u;
    T0TCR = 1u;
    T1PR = PCLK_HZ / 1000000u - 1u;
    T1CCR = (1u << 0) | (1u << 1) | (1u << 6) | (1u << 9);
    T1TCR = 2u;
    T1TCR = 1u;
    /* UART0 8N1 */
    U0LCR = 0x83u;
    U0DLL = PCLK_HZ / (16u * 921600u);
    U0DLM = 0u;
    U0LCR = 0x03u;
    U0FCR = 0x07u;
    /* SPI0 master, CPOL=1 CPHA=1 (MPU-6000 mode 3), 1 MHz for its registers */
    S0SPCCR = PCLK_HZ / 1000000u;
    S0SPCR = (1u << 3) | (1u << 4) | (1u << 5);
    /* I2C0 at 400 kHz */
    I2C0SCLH = PCLK_HZ / 800000u;
    I2C0SCLL = PCLK_HZ / 800000u;
    I2C0CONSET = 0x40u;
    /* PWM at 1 MHz ticks, PWM_PERIOD_US frames, single-edge outputs 2, 4, 5, 6 */
    PWMPR = PCLK_HZ / 1000000u - 1u;
    PWMMR0 = PWM_PERIOD_US;
    PWMPCR = (1u << 10) | (1u << 12) | (1u << 13) | (1u << 14);
    PWMTCR = 2u;
    PWMTCR = 9u;
}

int main(void)
{
    static mcu_t mcu;
    mcu_config_t config = {.sysid = 1, .limits = actuators_default_limits()};
    board_init();
    mcu_init(&mcu, &config);
    mcu_update_outputs(&mcu); /* disarmed outputs before anything else */
    uint32_t drdy_was = 0;
    for (;;) {
        uint32_t drdy = IO0PIN & IMU_DRDY;
        if (drdy && !drdy_was)
            mcu_frame(&mcu);
        drdy_was = drdy;
        while (U0LSR & UART_RX_READY)
            mcu_uart_rx(&mcu, (uint8_t)U0RBR);
        mcu_update_outputs(&mcu);
    }
}
