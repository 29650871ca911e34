/* Start-up for QEMU's mps2-an386 (Cortex-M4F) running a PIL program with newlib and
 * semihosting (tests/pil/README.md): vector table, .data/.bss set-up, FPU enable, argv from the
 * semihosting command line (qemu -semihosting-config ...,arg=prog,arg=a,arg=b), a fixed heap
 * for newlib's stdio, and fault handlers that end QEMU with a failure instead of hanging.
 * Linked with -nostartfiles, so it also provides _init/_fini. */
#include <stdint.h>
#include <stdlib.h>

#include "pil_board.h"

#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)
#define CPACR_CP10_CP11_FULL (0xFu << 20)

#define SEMIHOST_SYS_GET_CMDLINE 0x15
#define SEMIHOST_SYS_EXIT 0x18
#define SEMIHOST_ADP_RUNTIME_ERROR 0x20023u

#define PIL_ARGV_MAX 8
#define PIL_CMDLINE_MAX 512
#define PIL_STACK_PATTERN 0x5AA5C33Cu

extern uint32_t __data_load[], __data_start[], __data_end[], __bss_start[], __bss_end[];
extern uint32_t __stack_bottom[], __stack_top[];
extern char __heap_start[], __heap_end[];
extern void initialise_monitor_handles(void);
int main(int argc, char **argv);
void pil_an386_reset(void);
void _init(void);
void _fini(void);
void *_sbrk(ptrdiff_t incr);

static uintptr_t semihost(uintptr_t op, void *arg)
{
    register uintptr_t r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static void pil_an386_fault(void)
{
    (void)semihost(SEMIHOST_SYS_EXIT, (void *)(uintptr_t)SEMIHOST_ADP_RUNTIME_ERROR);
    for (;;) {
    }
}

typedef void (*pil_vector_t)(void);

__attribute__((section(".vectors"), used)) static const pil_vector_t pil_vectors[16] = {
    (pil_vector_t)(uintptr_t)__stack_top, pil_an386_reset,
    pil_an386_fault, pil_an386_fault, pil_an386_fault, pil_an386_fault, pil_an386_fault,
    pil_an386_fault, pil_an386_fault, pil_an386_fault, pil_an386_fault, pil_an386_fault,
    pil_an386_fault, pil_an386_fault, pil_an386_fault, pil_an386_fault,
};

void _init(void)
{
}

void _fini(void)
{
}

/* newlib's stdio buffers come from this fixed region. */
void *_sbrk(ptrdiff_t incr)
{
    static char *brk = __heap_start;
    if (incr < 0 || incr > __heap_end - brk) {
        return (void *)-1;
    }
    char *prev = brk;
    brk += incr;
    return prev;
}

/* Splits the semihosting command line at spaces (paths must not contain any). */
static int command_line(char **argv)
{
    static char line[PIL_CMDLINE_MAX];
    struct {
        char *buf;
        uintptr_t len;
    } block = {line, sizeof line - 1u};
    if (semihost(SEMIHOST_SYS_GET_CMDLINE, &block) != 0u || block.len >= sizeof line) {
        return 0;
    }
    line[block.len] = '\0';
    int argc = 0;
    for (char *p = line; *p != '\0' && argc < PIL_ARGV_MAX;) {
        while (*p == ' ') {
            *p++ = '\0';
        }
        if (*p != '\0') {
            argv[argc++] = p;
        }
        while (*p != '\0' && *p != ' ') {
            p++;
        }
    }
    argv[argc] = NULL;
    return argc;
}

void pil_an386_reset(void)
{
    SCB_CPACR |= CPACR_CP10_CP11_FULL;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    for (uint32_t *src = __data_load, *dst = __data_start; dst < __data_end;) {
        *dst++ = *src++;
    }
    for (uint32_t *dst = __bss_start; dst < __bss_end;) {
        *dst++ = 0u;
    }
    initialise_monitor_handles();
    static char *argv[PIL_ARGV_MAX + 1];
    int argc = command_line(argv);
    exit(main(argc, argv));
}

/* ---- stack measurement ---------------------------------------------------------------- */

static uint32_t *paint_top;

static uint32_t *stack_pointer(void)
{
    uint32_t *sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return sp;
}

static uint32_t *window_bottom(uint32_t *top)
{
    uint32_t *bottom = top - PIL_BOARD_STACK_WINDOW / sizeof *top;
    return bottom < __stack_bottom ? __stack_bottom : bottom;
}

void pil_board_stack_paint(void)
{
    paint_top = stack_pointer();
    for (uint32_t *p = window_bottom(paint_top); p < paint_top; p++) {
        *p = PIL_STACK_PATTERN;
    }
}

size_t pil_board_stack_peak(void)
{
    uint32_t *p = window_bottom(paint_top);
    while (p < paint_top && *p == PIL_STACK_PATTERN) {
        p++;
    }
    return (size_t)(paint_top - p) * sizeof *p;
}

const char *pil_board_name(void)
{
    return "mps2-an386 (Cortex-M4F, QEMU)";
}
