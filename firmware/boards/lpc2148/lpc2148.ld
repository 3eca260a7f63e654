/* LPC2148: 512 KiB flash (the last 12 KiB hold the boot loader), 32 KiB RAM. */
MEMORY
{
    flash (rx) : ORIGIN = 0x00000000, LENGTH = 500K
    ram (rwx)  : ORIGIN = 0x40000000, LENGTH = 32K - 288  /* the ISP uses the top */
}
ENTRY(_start)
SECTIONS
{
    .text : {
        KEEP(*(.vectors))
        *(.text*)
        *(.rodata*)
        . = ALIGN(4);
    } > flash
    .data : {
        __data_start = .;
        *(.data*)
        . = ALIGN(4);
        __data_end = .;
    } > ram AT > flash
    __data_load = LOADADDR(.data);
    .bss (NOLOAD) : {
        __bss_start = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > ram
    __stack_top = ORIGIN(ram) + LENGTH(ram);
    /DISCARD/ : { *(.ARM.exidx*) }
}
