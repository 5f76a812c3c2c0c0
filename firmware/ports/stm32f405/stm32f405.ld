/*
 * stm32f405.ld -- STM32F405RG (1 MiB flash, 128 KiB SRAM + 64 KiB CCM), no heap.
 *
 * Flash: sectors 0..10 (0x0800 0000 .. 0x080D FFFF, 896 KiB) hold the image; sector 11
 * (0x080E 0000 .. 0x080F FFFF, 128 KiB, RM0090 table 5) is reserved for the calibration
 * offsets log (flash_store.c). The last sector was chosen because the image never grows
 * into it and no flashing tool that writes the image (st-flash, dfu-util, a debugger
 * loading the .elf) erases it: saved offsets survive a firmware update; only a mass
 * erase clears them. Its erase time (1-2 s) is paid once per ~2000 saves (log, below).
 *
 * RAM: the stack sits at the bottom of SRAM1, below .data and .bss, so that an
 * overflow runs off the start of SRAM into unmapped memory and faults (Default_Handler
 * resets the chip) instead of silently corrupting variables. Its size is reserved here,
 * so arm-none-eabi-size reports the whole RAM use (data + bss, stack included).
 * CCM (0x1000 0000) is not used.
 */
ENTRY(Reset_Handler)

MEMORY
{
    FLASH   (rx)  : ORIGIN = 0x08000000, LENGTH = 896K
    STORAGE (r)   : ORIGIN = 0x080E0000, LENGTH = 128K
    RAM     (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
    CCM     (rw)  : ORIGIN = 0x10000000, LENGTH = 64K
}

__stack_size = DEFINED(__stack_size) ? __stack_size : 3072;
__storage_start = ORIGIN(STORAGE);
__storage_size = LENGTH(STORAGE);
__storage_sector = 11;

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > FLASH

    .text :
    {
        . = ALIGN(4);
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        _sstack = .;
        . = . + __stack_size;
        . = ALIGN(8);
        _estack = .;
    } > RAM

    .data :
    {
        . = ALIGN(4);
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH
    _sidata = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        _sbss = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    /* Not zeroed by the startup code: the QEMU variant's test options and offsets RAM,
     * written by QEMU's loader before the CPU starts (board_qemu.c). Empty on the board. */
    .noinit (NOLOAD) :
    {
        . = ALIGN(4);
        *(.noinit .noinit.*)
        . = ALIGN(4);
    } > RAM

    /* No heap: nothing may call malloc (tests/firmware checks the symbol table). */
}
