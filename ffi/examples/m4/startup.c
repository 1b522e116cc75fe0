/*
 * startup.c: a minimal bare-metal runtime for plan.c on the Cortex-M4F of QEMU's mps2-an386,
 * with no C library (-nostdlib -ffreestanding; memcpy/memset come from compiler_builtins in the
 * Rust static library).
 *
 * - vector table (initial stack pointer, reset, HardFault and SysTick handlers);
 * - reset: enables the FPU (CPACR), copies .data from flash, zeroes .bss, paints the free RAM
 *   for a stack high-water mark, calls drcc_example() and exits through semihosting;
 * - semihosting output (SYS_WRITE0) and exit (SYS_EXIT), via `bkpt 0xAB`;
 * - the step's instruction count, as in firmware/cortex-m: SysTick ticks (24-bit down-counter
 *   at the core clock, wraps counted in its interrupt), converted to instructions through a
 *   calibration loop of known length. Exact and reproducible only under QEMU's
 *   `-icount shift=0` (QEMU does not emulate DWT's cycle counter).
 */
#include <stddef.h>
#include <stdint.h>

void example_write(const char *s);
void example_step_begin(void);
void example_step_end(void);
int drcc_example(void);
void Reset_Handler(void);
void Default_Handler(void);
void HardFault_Handler(void);
void SysTick_Handler(void);

/* From the linker script. */
extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _stack_top;

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SCB_ICSR (*(volatile uint32_t *)0xE000ED04u)
#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)
#define ICSR_PENDSTSET (1u << 26)
#define RELOAD 0x00FFFFFFu
#define PAINT 0xDEADBEEFu
#define CAL_LOOPS 1000000u

/* ---- semihosting ------------------------------------------------------------------------ */

static int semihost(int op, const void *arg) {
    register int r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void example_write(const char *s) { semihost(0x04 /* SYS_WRITE0 */, s); }

static void __attribute__((noreturn)) semihost_exit(int ok) {
    /* SYS_EXIT with ADP_Stopped_ApplicationExit (QEMU exits 0) or RunTimeErrorUnknown (1). */
    semihost(0x18, (const void *)(uintptr_t)(ok ? 0x20026u : 0x20023u));
    for (;;) {
    }
}

/* ---- SysTick timing --------------------------------------------------------------------- */

static volatile uint32_t wraps;

void SysTick_Handler(void) { wraps++; }

static uint64_t ticks(void) {
    __asm__ volatile("cpsid i" ::: "memory");
    uint32_t w = wraps;
    uint32_t cvr = SYST_CVR;
    /* A wrap whose interrupt is still pending has reloaded the counter (high value). */
    if ((SCB_ICSR & ICSR_PENDSTSET) && cvr > RELOAD / 2) {
        w++;
    }
    __asm__ volatile("cpsie i" ::: "memory");
    return (uint64_t)w * (RELOAD + 1u) + (RELOAD - cvr);
}

static void calibration_loop(uint32_t n) {
    /* Two instructions per iteration: subs + bne. */
    __asm__ volatile("1: subs %0, %0, #1\n bne 1b" : "+r"(n)::"cc");
}

/* Ticks and peak stack of each step, in order (plan.c steps the paper configuration, then the
   small one). */
static uint64_t step_t0, step_ticks[2];
static uint32_t step_stack[2], *step_hi;
/* The first painted range's top, and the lowest stack address seen before the last repaint. */
static uint32_t *initial_hi, *overall_low = &_stack_top;
static unsigned steps;
static uint32_t *paint_stack(void);
static uint32_t *low_water(uint32_t *hi);

void example_step_begin(void) {
    /* Keep the low-water mark so far (initialisation's), then repaint for the step alone. */
    uint32_t *low = low_water(initial_hi);
    if (low < overall_low) {
        overall_low = low;
    }
    step_hi = paint_stack();
    step_t0 = ticks();
}
void example_step_end(void) {
    uint64_t t = ticks() - step_t0;
    uint32_t *low = low_water(step_hi);
    if (steps < 2u) {
        step_ticks[steps] = t;
        step_stack[steps] = (uint32_t)((uintptr_t)&_stack_top - (uintptr_t)low);
    }
    steps++;
}

/* ---- output helpers --------------------------------------------------------------------- */

static char *put_dec(char *out, uint64_t v) {
    char tmp[24];
    int n = 0;
    do {
        tmp[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v);
    while (n) {
        *out++ = tmp[--n];
    }
    *out = '\0';
    return out;
}

static char *put_str(char *out, const char *s) {
    while (*s) {
        *out++ = *s++;
    }
    *out = '\0';
    return out;
}

/* ---- stack high-water mark -------------------------------------------------------------- */

static uint32_t *paint_stack(void) {
    uint32_t *p = &_ebss;
    uint32_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    uint32_t *hi = (uint32_t *)((sp - 256u) & ~3u);
    while (p < hi) {
        *(volatile uint32_t *)p++ = PAINT;
    }
    return hi;
}

static uint32_t *low_water(uint32_t *hi) {
    uint32_t *p = &_ebss;
    while (p < hi && *(volatile uint32_t *)p == PAINT) {
        p++;
    }
    return p;
}

/* ---- reset ------------------------------------------------------------------------------ */

static void __attribute__((noinline)) init_memory(void) {
    uint32_t *src = &_sidata;
    for (uint32_t *dst = &_sdata; dst < &_edata;) {
        *dst++ = *src++;
    }
    for (uint32_t *dst = &_sbss; dst < &_ebss;) {
        *dst++ = 0;
    }
}

static void __attribute__((noinline)) run(void) {
    SYST_RVR = RELOAD;
    SYST_CVR = 0;
    SYST_CSR = 7u; /* core clock, interrupt, enable */
    while (SYST_CVR == 0) {
    }
    uint64_t t = ticks();
    calibration_loop(CAL_LOOPS);
    uint64_t cal = ticks() - t;
    t = ticks();
    calibration_loop(1);
    uint64_t empty = ticks() - t;
    uint64_t per = cal > empty ? cal - empty : 1;

    initial_hi = paint_stack();
    int failed = drcc_example();
    uint32_t *low = low_water(initial_hi);
    if (overall_low < low) {
        low = overall_low;
    }

    /* instructions = ticks * (2 * CAL_LOOPS) / per, rounded. */
    char line[160], *p;
    p = put_str(line, "instructions (valid under -icount shift=0): step paper = ");
    p = put_dec(p, (step_ticks[0] * (2u * CAL_LOOPS) + per / 2u) / per);
    p = put_str(p, " small = ");
    p = put_dec(p, (step_ticks[1] * (2u * CAL_LOOPS) + per / 2u) / per);
    p = put_str(p, "\npeak_stack_step = paper ");
    p = put_dec(p, step_stack[0]);
    p = put_str(p, " small ");
    p = put_dec(p, step_stack[1]);
    p = put_str(p, " bytes\nsystick_per_instruction_calibration = ");
    p = put_dec(p, cal);
    p = put_str(p, " ticks for ");
    p = put_dec(p, 2u * CAL_LOOPS);
    put_str(p, " instructions\n");
    example_write(line);
    uint32_t top = (uint32_t)(uintptr_t)&_stack_top;
    uint32_t ram = (uint32_t)(uintptr_t)&_sdata;
    uint32_t bss_end = (uint32_t)(uintptr_t)&_ebss;
    uint32_t lw = (uint32_t)(uintptr_t)low;
    p = put_str(line, "ram = ");
    p = put_dec(p, bss_end - ram);
    p = put_str(p, " bytes static (.data + .bss) + ");
    p = put_dec(p, top - lw);
    p = put_str(p, " bytes peak stack of ");
    p = put_dec(p, top - ram);
    p = put_str(p, " bytes budget, headroom ");
    p = put_dec(p, lw - bss_end);
    put_str(p, lw - bss_end >= 1024u ? " bytes (ok)\n" : " bytes (OVERFLOW)\n");
    example_write(line);
    semihost_exit(!failed && lw - bss_end >= 1024u);
}

void Reset_Handler(void) {
    /* Full access to CP10/CP11 (the FPU) before any floating-point instruction. */
    SCB_CPACR |= 0xFu << 20;
    __asm__ volatile("dsb\n isb" ::: "memory");
    init_memory();
    run();
}

void HardFault_Handler(void) {
    example_write("HardFault\n");
    semihost_exit(0);
}

void Default_Handler(void) {
    example_write("unexpected exception\n");
    semihost_exit(0);
}

/* The vector table: the initial stack pointer, then the handlers. */
typedef union {
    const void *stack;
    void (*handler)(void);
} vector_t;

__attribute__((section(".vectors"), used)) static const vector_t vectors[16] = {
    {.stack = &_stack_top},
    {.handler = Reset_Handler},
    {.handler = Default_Handler},   /* NMI */
    {.handler = HardFault_Handler}, /* HardFault */
    {.handler = Default_Handler},   /* MemManage */
    {.handler = Default_Handler},   /* BusFault */
    {.handler = Default_Handler},   /* UsageFault */
    {.stack = 0},
    {.stack = 0},
    {.stack = 0},
    {.stack = 0},
    {.handler = Default_Handler}, /* SVCall */
    {.handler = Default_Handler}, /* DebugMonitor */
    {.stack = 0},
    {.handler = Default_Handler}, /* PendSV */
    {.handler = SysTick_Handler},
};
