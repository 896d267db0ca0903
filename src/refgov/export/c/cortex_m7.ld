/* cortex_m7.ld: memory layout of QEMU's mps2-an500 (Cortex-M7, AN500) for refgov's replay.
 *
 * FLASH stands for the code memory (4 MB of SSRAM at 0 on this board, flash on a real part):
 * the vector table, the code and every static const table (.rodata). RAM holds .data (copied
 * from FLASH at reset), .bss and the stack. The governor's code is placed between
 * __refgov_text_start and __refgov_text_end so that an instruction counter can count it alone.
 */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(refgov_reset_handler)
__stack_top = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        . = ALIGN(4);
        __refgov_text_start = .;
        *refgov_governor.o(.text .text.*)
        __refgov_text_end = .;
        *(.text .text.*)
        . = ALIGN(4);
    } > FLASH

    .rodata :
    {
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    .data :
    {
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM AT > FLASH
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        __bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM
}
