/* Minimal start-up for the Cortex-M4F of QEMU's mps2-an386 (and similar boards): vector table, .data/.bss,
 * FPU enable, newlib's semihosting (rdimon) for printf, then main() and exit() (semihosting SYS_EXIT). */
#include <stdint.h>
#include <stdlib.h>

extern uint32_t __data_load__, __data_start__, __data_end__, __bss_start__, __bss_end__;
extern void __stack_top__(void); /* the linker's top of RAM, declared as a function to sit in the table */
extern int main(void);
extern void initialise_monitor_handles(void);
void Reset_Handler(void);
void Default_Handler(void);
void SysTick_Handler(void);

void _init(void);
void _fini(void);
void _init(void) {} /* newlib's init/fini hooks: nothing to run without -nostartfiles' crti/crtn */
void _fini(void) {}

void Default_Handler(void) {
  for (;;) {
  }
}

__attribute__((section(".isr_vector"), used)) static void (*const vectors[16])(void) = {
    __stack_top__, Reset_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, 0, 0, 0, 0, Default_Handler, Default_Handler, 0, Default_Handler,
    SysTick_Handler};

void Reset_Handler(void) {
  uint32_t *src = &__data_load__, *dst = &__data_start__;
  while (dst < &__data_end__) *dst++ = *src++;
  for (dst = &__bss_start__; dst < &__bss_end__;) *dst++ = 0u;
  *(volatile uint32_t*)0xE000ED88u |= 0xFu << 20; /* CPACR: full access to CP10, CP11 (the FPU) */
  __asm__ volatile("dsb\n isb");
  initialise_monitor_handles();
  exit(main());
}
