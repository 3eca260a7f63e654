/* LPC2148 reset: the vector table, the stacks, .data and .bss, then main. Interrupts stay off
 * (the board code polls). The boot loader checks the vectors' checksum; lpc21isp fills it. */
    .section .vectors, "ax"
    .arm
    .global _start
_start:
    ldr pc, =reset
    b .            /* undefined */
    b .            /* SWI */
    b .            /* prefetch abort */
    b .            /* data abort */
    .word 0        /* checksum */
    b .            /* IRQ */
    b .            /* FIQ */

    .text
reset:
    /* PLL: 12 MHz crystal x 5 = 60 MHz */
    ldr r0, =0xE01FC080
    mov r1, #0x24
    str r1, [r0, #4]          /* PLLCFG: M = 5, P = 2 */
    mov r1, #1
    str r1, [r0]              /* PLLCON: enable */
    mov r1, #0xAA
    mov r2, #0x55
    str r1, [r0, #0xC]
    str r2, [r0, #0xC]        /* PLLFEED */
1:  ldr r3, [r0, #8]
    tst r3, #0x400            /* PLOCK */
    beq 1b
    mov r1, #3
    str r1, [r0]              /* connect */
    mov r1, #0xAA
    str r1, [r0, #0xC]
    str r2, [r0, #0xC]
    ldr sp, =__stack_top
    ldr r0, =__data_load
    ldr r1, =__data_start
    ldr r2, =__data_end
2:  cmp r1, r2
    ldrlo r3, [r0], #4
    strlo r3, [r1], #4
    blo 2b
    ldr r1, =__bss_start
    ldr r2, =__bss_end
    mov r3, #0
3:  cmp r1, r2
    strlo r3, [r1], #4
    blo 3b
    bl main
    b .
