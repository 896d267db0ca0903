/* startup.c: reset code and vector table for refgov's bare-metal Cortex-M7 replay (mps2-an500).
 *
 * At reset: enable the FPU (CP10, CP11 full access in CPACR), copy .data from flash to RAM,
 * zero .bss, call main, and end the emulation through semihosting with main's status.
 */
#include <stdint.h>

#include "semihost.h"

extern uint32_t __data_start, __data_end, __data_load, __bss_start, __bss_end, __stack_top;
int main(void);
void refgov_reset_handler(void);

static void refgov_default_handler(void)
{
    refgov_semihost_exit(3); /* any fault ends the run with a failure status */
}

#define CPACR (*(volatile uint32_t *)0xE000ED88u)

void refgov_reset_handler(void)
{
    uint32_t *src = &__data_load, *dst = &__data_start;
    CPACR |= 0xFu << 20; /* CP10 and CP11: full access */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    while (dst < &__data_end)
        *dst++ = *src++;
    for (dst = &__bss_start; dst < &__bss_end; ++dst)
        *dst = 0u;
    refgov_semihost_exit(main());
}

/* Initial stack pointer, reset, then NMI, HardFault, MemManage, BusFault, UsageFault. */
__attribute__((section(".vectors"), used)) static void (*const refgov_vectors[])(void) = {
    (void (*)(void))(uintptr_t)&__stack_top,
    refgov_reset_handler,
    refgov_default_handler,
    refgov_default_handler,
    refgov_default_handler,
    refgov_default_handler,
    refgov_default_handler,
};
