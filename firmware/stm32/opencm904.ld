/* OpenCM 9.04 (STM32F103CB) application behind the ROBOTIS bootloader.
 * Flash: bootloader 0x08000000-0x08002FFF; application 0x08003000, 114 KB (up to the
 * parameter pages at 0x0801F800 the last 2 KB are reserved: 0x08003000 + 114 KB = 0x0801F800).
 * RAM: 20 KB at 0x20000000; _estack at 0x20005000 as in the ROBOTIS core.
 * No heap: nothing defines _sbrk/end for malloc, so any use of malloc/new fails to link. */
ENTRY(Reset_Handler)

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08003000, LENGTH = 114K
    PARAMS (r)  : ORIGIN = 0x0801F800, LENGTH = 2K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 20K
}

/* Reserved at the top of RAM for the main stack; the size report prints it. */
STACK_SIZE = 4K;
_estack = ORIGIN(RAM) + LENGTH(RAM);
/* The fault record lives at a fixed address just below the stack reserve, far from both the
 * bootloader's variables (bottom of RAM) and its stack (top of RAM), so it survives the trip
 * through the bootloader after a fault reset. */
NOINIT_SIZE = 64;
__noinit_start = _estack - STACK_SIZE - NOINIT_SIZE;
__params_start = ORIGIN(PARAMS);
__params_end = ORIGIN(PARAMS) + LENGTH(PARAMS);

SECTIONS
{
    .isr_vector : {
        . = ALIGN(4);
        KEEP(*(.isr_vector))
        . = ALIGN(4);
    } > FLASH

    /* The image id block (stm32/image_id.hpp), right after the 59-word vector table, where
     * the host's image check looks for it (offset 236). */
    .image_id : {
        KEEP(*(.image_id))
    } > FLASH

    .text : {
        *(.text*)
        KEEP(*(.init)) KEEP(*(.fini))
        . = ALIGN(4);
    } > FLASH

    .rodata : {
        *(.rodata*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > FLASH

    .init_array : {
        . = ALIGN(4);
        __init_array_start = .;
        KEEP(*(SORT(.init_array.*)))
        KEEP(*(.init_array*))
        __init_array_end = .;
    } > FLASH

    _sidata = LOADADDR(.data);
    .data : {
        . = ALIGN(4);
        _sdata = .;
        *(.data*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH

    .bss (NOLOAD) : {
        . = ALIGN(4);
        _sbss = .;
        *(.bss*) *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    ASSERT(_ebss <= __noinit_start, "static RAM, fault record and stack do not fit in 20 KB")

    /* Survives a reset (not zeroed): the fault record read after the next boot. */
    .noinit __noinit_start (NOLOAD) : {
        KEEP(*(.noinit*))
    } > RAM
    ASSERT(SIZEOF(.noinit) <= NOINIT_SIZE, "fault record larger than its slot")

    .stack (_estack - STACK_SIZE) (NOLOAD) : {
        _sstack = .;
        . = . + STACK_SIZE;
    } > RAM

    ASSERT(ADDR(.isr_vector) == ORIGIN(FLASH), "vector table must start the image (0x08003000)")
    ASSERT(SIZEOF(.isr_vector) == 4 * (16 + 43), "vector table: 16 system entries, 43 IRQs")
    ASSERT(ADDR(.image_id) == ORIGIN(FLASH) + 236, "image id block right after the vectors")
    ASSERT(SIZEOF(.image_id) == 28, "image id block: 28 bytes")

    /DISCARD/ : { *(.ARM.extab*) *(.fini_array*) }
}
