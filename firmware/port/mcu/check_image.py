#!/usr/bin/env python3
"""Checks on the linked STM32F407 image (build/mcu/tsc-robot-stm32f4.elf), with binutils.

  check_image.py budget  ELF FLASH_MAX RAM_MAX   flash and RAM use against the budget
  check_image.py symbols ELF                     no heap, no stdio, no double-precision math
  check_image.py vectors ELF                     the vector table holds the port's handlers

Each prints what it found and exits 1 when the image breaks the rule.
"""
import os
import re
import struct
import subprocess
import sys
import tempfile

FLASH = (0x08000000, 0x08100000)
RAM = (0x20000000, 0x20020000)

HEAP_STDIO = {
    "malloc", "free", "calloc", "realloc", "memalign", "aligned_alloc", "posix_memalign",
    "_malloc_r", "_free_r", "_calloc_r", "_realloc_r", "_sbrk", "_sbrk_r", "sbrk",
    "printf", "sprintf", "snprintf", "vprintf", "vsprintf", "vsnprintf", "fprintf", "vfprintf",
    "iprintf", "siprintf", "sniprintf", "fiprintf", "vfiprintf", "_printf_r", "_sprintf_r",
    "_vfprintf_r", "_svfprintf_r", "_vfiprintf_r", "_svfiprintf_r", "puts", "fputs", "putchar",
    "fputc", "putc", "fwrite", "fopen", "fclose", "fflush", "scanf", "sscanf", "getchar",
    "_puts_r", "_fputs_r", "_write", "_write_r", "_read", "_read_r", "__sinit", "exit", "abort",
    "atexit", "__assert_func",
}
DOUBLE_LIBM = {
    "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "exp2",
    "expm1", "log", "log2", "log10", "log1p", "pow", "sqrt", "cbrt", "hypot", "floor", "ceil",
    "round", "trunc", "rint", "lrint", "llrint", "lround", "nearbyint", "fmod", "remainder",
    "fabs", "fmin", "fmax", "copysign", "scalbn", "ldexp", "frexp", "modf",
}
# libgcc's soft-float double helpers (__aeabi_dadd, __adddf3, __extendsfdf2, ...) and fdlibm's
# double kernels (__ieee754_pow, __kernel_sin, ...; their float versions end in f).
DOUBLE_HELPER = re.compile(r"^(__aeabi_d\w*|__aeabi_(f|i|ui|l|ul)2d|__[a-z]*df[0-9]|__[a-z]*df(sf2|si|di)"
                           r"|__float(un)?[sd]idf|__ieee754_\w*[^f]|__kernel_\w*[^f])$")
# libgcc's soft-float single helpers (__aeabi_fadd, __addsf3, __aeabi_ul2f, __floatundisf, ...):
# the FPU does single-precision arithmetic and 32-bit conversions itself, so one of these in
# the image is code that converts a 64-bit integer (or similar) without need, about 700 B.
SOFT_FLOAT = re.compile(r"^(__aeabi_f(add|sub|rsub|mul|div|cmp\w*)|__aeabi_u?[il]2f|__aeabi_f2u?lz"
                        r"|__[a-z]*sf3|__float(un)?[sd]isf|__fix(uns)?sf[sd]i)$")


def run(*cmd):
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def symbols(elf):
    """name -> (value, type) for every symbol nm lists (defined or undefined)."""
    out = {}
    for line in run("arm-none-eabi-nm", "-P", elf).splitlines():
        parts = line.split()
        if len(parts) >= 2:
            value = int(parts[2], 16) if len(parts) >= 3 and parts[1] not in "Uw" else None
            out[parts[0]] = (value, parts[1])
    return out


def sections(elf):
    """(name, size, vma, lma, flags) from objdump -h."""
    rows = []
    lines = run("arm-none-eabi-objdump", "-h", elf).splitlines()
    for i, line in enumerate(lines):
        m = re.match(r"\s*\d+\s+(\S+)\s+([0-9a-f]+)\s+([0-9a-f]+)\s+([0-9a-f]+)", line)
        if m and i + 1 < len(lines):
            rows.append((m.group(1), int(m.group(2), 16), int(m.group(3), 16), int(m.group(4), 16),
                         lines[i + 1].strip()))
    return rows


def inside(addr, region):
    return region[0] <= addr < region[1]


def check_budget(elf, flash_max, ram_max):
    flash = ram = stack = 0
    detail = []
    for name, size, vma, lma, flags in sections(elf):
        if size == 0 or "ALLOC" not in flags:
            continue
        if "LOAD" in flags and inside(lma, FLASH):
            flash += size
        if inside(vma, RAM):
            ram += size
            stack += size if name == ".stack" else 0
            detail.append(f"{name} {size}")
    ok = flash <= flash_max and ram <= ram_max
    print(f"mcu image {elf}: flash {flash} of {flash_max} bytes ({100.0 * flash / flash_max:.1f}%), "
          f"RAM {ram} of {ram_max} bytes ({100.0 * ram / ram_max:.1f}%; {', '.join(detail)})"
          f"{'' if ok else ' -- OVER BUDGET'}")
    return 0 if ok else 1


def check_symbols(elf):
    syms = symbols(elf)
    heap_stdio = sorted(n for n in syms if n in HEAP_STDIO)
    double = sorted(n for n in syms if n in DOUBLE_LIBM or DOUBLE_HELPER.match(n))
    soft = sorted(n for n in syms if SOFT_FLOAT.match(n))
    float_libm = sorted(n for n in syms if n.endswith("f") and n[:-1] in DOUBLE_LIBM)
    print(f"mcu image symbols: heap/stdio: {', '.join(heap_stdio) or 'none'}; "
          f"double-precision math: {', '.join(double) or 'none'}; "
          f"soft-float single helpers: {', '.join(soft) or 'none'}; "
          f"single-precision libm linked: {', '.join(float_libm) or 'none'}")
    return 1 if heap_stdio or double or soft else 0


def check_vectors(elf):
    syms = symbols(elf)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "vectors.bin")
        run("arm-none-eabi-objcopy", "-O", "binary", "-j", ".isr_vector", elf, path)
        with open(path, "rb") as f:
            data = f.read()
    words = [w for (w,) in struct.iter_unpack("<I", data)]
    expect = {0: "__stack_top", 1: "tsc_mcu_reset", 15: "tsc_mcu_loop_timer_isr",
              16 + 19: "tsc_bxcan_tx_isr", 16 + 20: "tsc_bxcan_rx0_isr", 16 + 22: "tsc_bxcan_sce_isr",
              16 + 38: "tsc_usart_isr"}
    problems = []
    if len(words) != 16 + 82:
        problems.append(f"{len(words)} vectors, expected 98")
    for i, word in enumerate(words):
        name = expect.get(i, "tsc_mcu_fault")
        want = syms.get(name, (None,))[0]
        if want is None:
            problems.append(f"symbol {name} missing")
            continue
        want = want if i == 0 else want | 1  # handlers are Thumb code
        if word != want:
            problems.append(f"vector {i}: {word:#010x}, expected {name} ({want:#010x})")
    print(f"mcu image vectors: {len(words)} entries, "
          f"{'handlers in place' if not problems else '; '.join(problems)}")
    return 1 if problems else 0


def main(argv):
    if len(argv) == 5 and argv[1] == "budget":
        return check_budget(argv[2], int(argv[3]), int(argv[4]))
    if len(argv) == 3 and argv[1] == "symbols":
        return check_symbols(argv[2])
    if len(argv) == 3 and argv[1] == "vectors":
        return check_vectors(argv[2])
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
