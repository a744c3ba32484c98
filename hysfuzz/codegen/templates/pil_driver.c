{{ banner }}/* Processor-in-the-loop driver of {{ name }}: the closed loop with the exported plant, one line per sample
 * ("k y u", %.9g: float round-trips), the same source on the host and on the target. On the target
 * (HYSFUZZ_PIL_TARGET) it also counts the SysTick ticks of the controller's steps and of a calibration loop
 * of known length, and prints "ticks <step ticks> <calibration ticks> <calibration instructions> <steps>".
 * With HYSFUZZ_PIL_PERTURB=e (host only) the plant is fed u (1 + e): the run that measures how much the closed
 * loop amplifies a last-bit error in u (hysfuzz.codegen.pil).
 *
 * Host:   cc {{ cflags }} -o pil pil_driver.c {{ name }}.c {{ name }}_casadi.c {{ name }}_plant.c -lm
 * Target: see hysfuzz's docs/codegen.md (arm-none-eabi-gcc, pil_startup.c, pil_mps2_an386.ld).
 */
#include <stdio.h>

#include "{{ name }}_casadi.h"
#include "{{ name }}.h"
#include "{{ name }}_plant.h"

#ifdef HYSFUZZ_PIL_TARGET
#include <stdint.h>
#define SYST_CSR (*(volatile uint32_t*)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t*)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t*)0xE000E018u)
volatile uint32_t hysfuzz_systick_wraps;
void SysTick_Handler(void) { hysfuzz_systick_wraps++; }
static uint64_t ticks(void) {  /* SysTick counts down from 2^24 - 1; the handler counts the wraps */
  uint32_t w, v;
  do {
    w = hysfuzz_systick_wraps;
    v = SYST_CVR;
  } while (w != hysfuzz_systick_wraps);
  return ((uint64_t)w << 24) + (0xFFFFFFu - v);
}
/* the stack high-water mark of the steps: before each step the 4 KiB below the current SP are painted with a
 * pattern, after it the deepest word no longer holding it gives the bytes the step used (its frames, libm's and
 * an interrupt frame if SysTick wrapped during it) */
#define PAINT_WORDS 1024u
#define PAINT 0xC5A5C5A5u
/* paints below main's own stack pointer (main's locals are above it; ARM has no red zone), read into top */
#define PAINT_BELOW_SP(top)                                                       \
  do {                                                                            \
    uint32_t j_;                                                                  \
    volatile uint32_t* lo_;                                                       \
    __asm__ volatile("mov %0, sp" : "=r"(top));                                   \
    lo_ = (volatile uint32_t*)(uintptr_t)((top) - 4u * PAINT_WORDS);              \
    for (j_ = 0; j_ < PAINT_WORDS; ++j_) lo_[j_] = PAINT;                         \
  } while (0)
static uint32_t stack_used(uint32_t top) {
  volatile uint32_t* lo = (volatile uint32_t*)(uintptr_t)(top - 4u * PAINT_WORDS);
  uint32_t j = 0;
  while (j < PAINT_WORDS && lo[j] == PAINT) ++j;
  return 4u * (PAINT_WORDS - j);
}
static void calibrate(uint32_t n) {  /* 2 instructions per iteration: subs, bne */
  __asm__ volatile("1: subs %0, %0, #1\n bne 1b" : "+r"(n) : : "cc");
}
#endif

int main(void) {
  static const {{ name }}_plant_real x0[{{ N }}_N] = { {{ x0|c_real_array }} };
  static const {{ name }}_plant_real h0[{{ nh }}] = { {{ h0|c_real_array }} };
  static {{ name }}_t ctl;
  {{ name }}_real x[{{ N }}_N], r[{{ N }}_N + 1], u = 0;
  {{ name }}_plant_real xd[{{ N }}_N], hd[{{ nh }}], xn[{{ N }}_N], hn[{{ nh }}], w, t, up, ud, rd[{{ N }}_N + 1];
  const {{ name }}_plant_real* arg[{{ name }}_plant_sample_SZ_ARG + {{ name }}_reference_SZ_ARG];
  {{ name }}_plant_real* res[{{ name }}_plant_sample_SZ_RES + {{ name }}_reference_SZ_RES];
  {{ name }}_plant_int iw[{{ name }}_plant_sample_SZ_IW + {{ name }}_reference_SZ_IW + 1];
  {{ name }}_plant_real wk[{{ name }}_plant_sample_SZ_W + {{ name }}_reference_SZ_W + 1];
  long k, steps = {{ steps }};
  int i;
#ifdef HYSFUZZ_PIL_TARGET
  uint64_t t0, step_ticks = 0, c0, cal;
  uint32_t top, used, stack_max = 0;
  SYST_RVR = 0xFFFFFFu;
  SYST_CVR = 0u;
  SYST_CSR = 7u;  /* processor clock, interrupt on wrap, enable */
#endif
  {{ name }}_init(&ctl);
  for (i = 0; i < {{ N }}_N; ++i) xd[i] = x0[i];
  for (i = 0; i < {{ nh }}; ++i) hd[i] = h0[i];
  for (k = 0; k <= steps; ++k) {
    t = ({{ name }}_plant_real)((double)k * {{ m['sample_time']|fmt('.17g') }});  /* the designed Ts in double, as the simulator's t */
    arg[0] = &t;
    res[0] = rd;
    {{ name }}_reference(arg, res, iw, wk, 0);
    for (i = 0; i < {{ N }}_N; ++i) x[i] = xd[i];
    for (i = 0; i <= {{ N }}_N; ++i) r[i] = rd[i];
    up = ctl.u_prev;
#ifdef HYSFUZZ_PIL_TARGET
    PAINT_BELOW_SP(top);
    t0 = ticks();
#endif
    if ({{ name }}_step(&ctl, x, r, 0, &u) != {{ N }}_OK) printf("step %ld rejected\n", k);
#ifdef HYSFUZZ_PIL_TARGET
    step_ticks += ticks() - t0;
    used = stack_used(top);
    if (used > stack_max) stack_max = used;
#endif
    printf("%ld %.9g %.9g\n", k, (double)xd[0], (double)u);
    if (k == steps) break;
    ud = u;
#ifdef HYSFUZZ_PIL_PERTURB  /* the host's sensitivity run: the plant gets u with a relative error of one epsilon */
    ud = ud + ud * ({{ name }}_plant_real)HYSFUZZ_PIL_PERTURB;
#endif
    arg[0] = xd;
    arg[1] = hd;
    arg[2] = &up;
    arg[3] = &ud;
    arg[4] = &t;
    res[0] = xn;
    res[1] = hn;
    res[2] = &w;
    {{ name }}_plant_sample(arg, res, iw, wk, 0);
    for (i = 0; i < {{ N }}_N; ++i) xd[i] = xn[i];
    for (i = 0; i < {{ nh }}; ++i) hd[i] = hn[i];
  }
#ifdef HYSFUZZ_PIL_TARGET
  c0 = ticks();
  calibrate(1000000u);
  cal = ticks() - c0;
  printf("ticks %lu %lu %lu %ld\n", (unsigned long)step_ticks, (unsigned long)cal, 2000000ul, steps + 1);
  printf("stack %lu %lu\n", (unsigned long)stack_max, (unsigned long)(4u * PAINT_WORDS));
#endif
  return 0;
}
