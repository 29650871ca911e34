/* STM32F407 (1 MB flash at 0x0800 0000, 112 + 16 KB contiguous SRAM at 0x2000 0000) for the
 * robot controller image. The project's budget (64 KiB flash, 12 KiB RAM) is checked by
 * `make cross` on the linked image; these are the chip's real sizes. The image stays in
 * sectors 0-3 (64 KiB): sector 4 at 0x0801 0000 holds the provisioned key page
 * (tsc_mcu_keys.h), which flashing the image never erases.
 * RAM layout: stack first, so an overflow runs off the bottom of SRAM into reserved space and
 * faults (then the watchdog resets) instead of silently corrupting .data or .bss. */
ENTRY(tsc_mcu_reset)

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 1024K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}

TSC_MCU_STACK_SIZE = 2048;

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
    .text : { *(.text*) *(.rodata*) . = ALIGN(4); } > FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH

    .stack (NOLOAD) : ALIGN(8)
    {
        __stack_bottom = .;
        . += TSC_MCU_STACK_SIZE;
        __stack_top = .;
    } > RAM
    .data : ALIGN(4)
    {
        __data_start = .;
        *(.data*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM AT > FLASH
    __data_load = LOADADDR(.data);
    .bss (NOLOAD) : ALIGN(4)
    {
        __bss_start = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM
}

/* The key page (flash sector 4) is not the image's to overwrite. */
ASSERT(LOADADDR(.data) + SIZEOF(.data) <= 0x08010000, "the image reaches the key page at 0x08010000")

