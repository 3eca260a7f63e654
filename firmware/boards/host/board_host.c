/* The host board: the MCU core on a PC, its UART a pseudo-terminal, its sensors and PWM outputs
 * the simulator's (board_link.h). The autopilot opens the pty's device as it opens the real
 * board's serial port. */
#define _XOPEN_SOURCE 600
#define _DEFAULT_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <unistd.h>

#include "../../core/mcu.h"
#include "board_link.h"

static struct {
    uint64_t t_us;
    board_imu_t imu;
    board_mag_t mag;
    int mag_new, sonar_new;
    uint16_t echo_us, adc[2];
    uint32_t period_us[2];
    uint16_t pwm[BOARD_PWM_CHANNELS];
    int uart; /* the pty master */
    int fault;
    int rx_countdown; /* FAULT_FLIP_RX_BIT: received bytes until the flipped one */
} hw;

uint64_t board_time_us(void) { return hw.t_us; }
void board_imu_read(board_imu_t *out) { *out = hw.imu; }

int board_mag_read(board_mag_t *out)
{
    if (!hw.mag_new)
        return 0;
    *out = hw.mag;
    hw.mag_new = 0;
    return 1;
}

int board_sonar_read(uint16_t *echo_us)
{
    if (!hw.sonar_new)
        return 0;
    *echo_us = hw.echo_us;
    hw.sonar_new = 0;
    return 1;
}

uint16_t board_adc_read(int channel) { return hw.adc[channel]; }
uint32_t board_encoder_period_us(int rotor) { return hw.period_us[rotor]; }
void board_pwm_write(int channel, uint16_t pulse_us) { hw.pwm[channel] = pulse_us; }

size_t board_uart_write(const uint8_t *data, size_t len)
{
    uint8_t copy[HAL_BURST_MAX];
    if ((hw.fault == FAULT_DROP_TX_BYTE || hw.fault == FAULT_FLIP_TX_BIT) && len > 24 &&
        len <= sizeof copy) {
        memcpy(copy, data, len);
        if (hw.fault == FAULT_DROP_TX_BYTE) {
            memmove(copy + 20, copy + 21, len - 21);
            len--;
        } else {
            copy[24] ^= 0x10;
        }
        hw.fault = 0;
        data = copy;
    }
    ssize_t n = write(hw.uart, data, len);
    return n < 0 ? 0 : (size_t)n;
}

static int read_exact(int fd, void *buf, size_t len)
{
    uint8_t *p = buf;
    while (len > 0) {
        ssize_t n = read(fd, p, len);
        if (n <= 0) {
            if (n < 0 && errno == EINTR)
                continue;
            return -1;
        }
        p += n;
        len -= (size_t)n;
    }
    return 0;
}

static void write_exact(int fd, const void *buf, size_t len)
{
    const uint8_t *p = buf;
    while (len > 0) {
        ssize_t n = write(fd, p, len);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0)
            exit(3); /* the simulator is gone */
        p += n;
        len -= (size_t)n;
    }
}

/* Little-endian fields (the host is little-endian; memcpy keeps it alignment-safe). */
static uint64_t get_u64(const uint8_t *p) { uint64_t v; memcpy(&v, p, 8); return v; }
static int16_t get_i16(const uint8_t *p) { int16_t v; memcpy(&v, p, 2); return v; }
static uint16_t get_u16(const uint8_t *p) { uint16_t v; memcpy(&v, p, 2); return v; }
static uint32_t get_u32(const uint8_t *p) { uint32_t v; memcpy(&v, p, 4); return v; }

static void send_outputs(const mcu_t *m, uint64_t t_us)
{
    uint8_t rec[1 + LINK_OUTPUTS_BYTES];
    uint8_t *p = rec;
    *p++ = LINK_OUTPUTS;
    memcpy(p, &t_us, 8); p += 8;
    memcpy(p, hw.pwm, 8); p += 8;
    *p++ = (uint8_t)m->actuators.state;
    *p++ = (uint8_t)m->frame_answered;
    uint32_t counts[4] = {m->frames_sent, m->codec.rx_ok, m->codec.rx_rejected, m->stale_answers};
    memcpy(p, counts, 16);
    write_exact(STDOUT_FILENO, rec, sizeof rec);
}

static void take_sensors(const uint8_t *p)
{
    hw.t_us = get_u64(p); p += 8;
    for (int i = 0; i < 3; i++, p += 2) hw.imu.gyro[i] = get_i16(p);
    for (int i = 0; i < 3; i++, p += 2) hw.imu.accel[i] = get_i16(p);
    uint8_t fresh = *p++;
    for (int i = 0; i < 3; i++, p += 2) hw.mag.field[i] = get_i16(p);
    hw.echo_us = get_u16(p); p += 2;
    hw.adc[BOARD_ADC_BATTERY_V] = get_u16(p); p += 2;
    hw.adc[BOARD_ADC_BATTERY_I] = get_u16(p); p += 2;
    hw.period_us[0] = get_u32(p); p += 4;
    hw.period_us[1] = get_u32(p);
    hw.mag_new = fresh & 1;
    hw.sonar_new = (fresh >> 1) & 1;
}

static int open_uart(void)
{
    int master = posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0)
        return -1;
    const char *name = ptsname(master);
    if (name == NULL)
        return -1;
    /* The board holds the cable's far end open too, so the line stays up while the autopilot
     * closes and reopens it (no EIO on the master), and raw from the start (no echo). */
    int slave = open(name, O_RDWR | O_NOCTTY);
    struct termios tio;
    if (slave < 0 || tcgetattr(slave, &tio) != 0)
        return -1;
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    uint16_t n = (uint16_t)strlen(name);
    uint8_t head[3] = {LINK_UART, (uint8_t)(n & 0xFF), (uint8_t)(n >> 8)};
    write_exact(STDOUT_FILENO, head, 3);
    write_exact(STDOUT_FILENO, name, n);
    return master;
}

int main(int argc, char **argv)
{
    mcu_config_t config = {.sysid = 1, .limits = actuators_default_limits()};
    for (int i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--sysid") == 0)
            config.sysid = (uint8_t)atoi(argv[i + 1]);
    }
    hw.uart = open_uart();
    if (hw.uart < 0) {
        perror("ultraswarm-mcu: pty");
        return 2;
    }
    static mcu_t mcu;
    mcu_init(&mcu, &config);
    struct pollfd fds[2] = {{STDIN_FILENO, POLLIN, 0}, {hw.uart, POLLIN, 0}};
    for (;;) {
        if (poll(fds, 2, -1) < 0) {
            if (errno == EINTR)
                continue;
            return 2;
        }
        if (fds[1].revents & POLLIN) {
            uint8_t buf[512];
            ssize_t n = read(hw.uart, buf, sizeof buf);
            for (ssize_t i = 0; i < n; i++) {
                if (hw.fault == FAULT_FLIP_RX_BIT && --hw.rx_countdown == 0) {
                    buf[i] ^= 0x10; /* inside the packet, past its header: a CRC failure */
                    hw.fault = 0;
                }
                if (mcu_uart_rx(&mcu, buf[i]))
                    send_outputs(&mcu, mcu.frame_t_us);
            }
        }
        if (fds[0].revents & (POLLIN | POLLHUP)) {
            uint8_t type, rec[LINK_SENSORS_BYTES];
            if (read_exact(STDIN_FILENO, &type, 1) != 0)
                return 0; /* the simulator closed the link */
            switch (type) {
            case LINK_SENSORS:
                if (read_exact(STDIN_FILENO, rec, LINK_SENSORS_BYTES) != 0)
                    return 0;
                take_sensors(rec);
                mcu_frame(&mcu);
                break;
            case LINK_RESEND:
                mcu_resend(&mcu);
                break;
            case LINK_QUERY:
                if (read_exact(STDIN_FILENO, rec, 8) != 0)
                    return 0;
                hw.t_us = get_u64(rec);
                mcu_update_outputs(&mcu);
                send_outputs(&mcu, mcu.frame_t_us);
                break;
            case LINK_FAULT:
                if (read_exact(STDIN_FILENO, rec, 1) != 0)
                    return 0;
                hw.fault = rec[0];
                hw.rx_countdown = 16;
                break;
            case LINK_EXIT:
                return 0;
            default:
                fprintf(stderr, "ultraswarm-mcu: unknown link record 0x%02x\n", type);
                return 2;
            }
        }
    }
}
