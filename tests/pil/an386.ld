/* QEMU mps2-an386 (Cortex-M4F, AN386 FPGA image) for the PIL images: code in SSRAM1 at 0x0,
 * data in SSRAM2/3 at 0x20000000 (the AN386 memory map, as QEMU models it). The stack sits at the bottom of RAM so
 * an overflow faults instead of running into .data. */
ENTRY(pil_an386_reset)

MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

PIL_STACK_SIZE = 64K;
PIL_HEAP_SIZE = 64K;

SECTIONS
{
    .vectors : { KEEP(*(.vectors)) } > CODE
    .text : { *(.text*) *(.rodata*) . = ALIGN(4); } > CODE
    .ARM.exidx : { *(.ARM.exidx*) } > CODE
    __data_load = LOADADDR(.data);

    .stack (NOLOAD) : ALIGN(8) { __stack_bottom = .; . += PIL_STACK_SIZE; __stack_top = .; } > RAM
    .data : ALIGN(4) { __data_start = .; *(.data*) . = ALIGN(4); __data_end = .; } > RAM AT > CODE
    .bss (NOLOAD) : ALIGN(4) { __bss_start = .; *(.bss*) *(COMMON) . = ALIGN(4); __bss_end = .; } > RAM
    .heap (NOLOAD) : ALIGN(8) { __heap_start = .; . += PIL_HEAP_SIZE; __heap_end = .; } > RAM
    end = __heap_start;
}
