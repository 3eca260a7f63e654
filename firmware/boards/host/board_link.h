/* The host board's link to the simulator (its stdin and stdout): the SITL world plays the
 * helicopter's hardware. Little-endian records, each a type byte and a fixed payload:
 *
 * world -> board
 *   'S' sensors, 41 B: u64 t_us; i16 gyro[3], accel[3] (counts); u8 new (bit 0 mag, bit 1
 *       sonar); i16 mag[3] (counts); u16 sonar echo (us); u16 adc battery V, adc battery I;
 *       u32 encoder period (us) upper, lower. The board runs one frame at t_us.
 *   'R' resend the last frame's burst (no payload).
 *   'Q' u64 t_us: the clock moves to t_us without a frame; answer with 'P' at once.
 *   'F' u8 fault on the UART: 1 drop a byte of the next burst sent, 2 flip a bit in the next
 *       burst sent, 3 flip a bit in the 16th byte received from now.
 *   'X' exit.
 * board -> world
 *   'U' u16 n, n bytes: the UART's device path (once, first).
 *   'P' outputs, 34 B: u64 t_us (the frame); u16 pwm[4] (us: upper, lower, roll, pitch); u8
 *       output state (0 disarmed, 1 normal, 2 hold, 3 cut); u8 answered (the autopilot's frame
 *       for t_us arrived); u32 frames sent, actuator frames accepted, rx rejected, stale
 *       answers. Sent when a frame's answer is accepted, and for every 'Q'.
 */
#ifndef US_BOARD_LINK_H
#define US_BOARD_LINK_H

#define LINK_SENSORS 'S'
#define LINK_RESEND 'R'
#define LINK_QUERY 'Q'
#define LINK_FAULT 'F'
#define LINK_EXIT 'X'
#define LINK_UART 'U'
#define LINK_OUTPUTS 'P'

#define LINK_SENSORS_BYTES 41
#define LINK_OUTPUTS_BYTES 34

#define FAULT_DROP_TX_BYTE 1
#define FAULT_FLIP_TX_BIT 2
#define FAULT_FLIP_RX_BIT 3

#endif
