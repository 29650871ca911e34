#!/usr/bin/env python3
"""Cost of one function (tsc_reg_step by default) on the Cortex-M4F build, from QEMU's
execution trace.

usage: regcost.py ELF EXEC_LOG [FUNCTION [warm|cold|report [BUDGET_US]]]

Exit status 1 when the worst call's estimate exceeds the budget: the zero-wait-state one
(warm, the default: the loop's code stays in the ART cache at 100 Hz), the cold-cache one
(cold), or never (report).

EXEC_LOG comes from running ELF (pil-regcost) under
    qemu-system-arm -machine mps2-an386 ... -singlestep -d exec,nochain -D EXEC_LOG
so that it holds one line per executed instruction with its address. Every call of
FUNCTION is cut out of it (from its entry to the return address after a `bl` that calls
it) and measured:

  instructions  exact count of executed instructions, callees (sinf, atan2f, powf ...) included
  cycles        an estimate from the executed instruction mix with the Cortex-M4 timings of the
                ARM Cortex-M4 TRM (integer and FPU tables): 1 cycle by default; loads and stores
                2; LDRD/STRD 3; LDM/STM/PUSH/POP and VLDM/VSTM/VPUSH/VPOP 1+N; MLA/MLS 2;
                SDIV/UDIV 12 (their worst); VMLA/VMLS/VFMA family 3; VDIV and VSQRT 14; a taken
                branch, a call or a write to pc 1+P with the pipeline refill P = 3 (the worst).
                Zero flash wait states assumed (the code sits in the ART cache, as it does in a
                loop running every 10 ms)
  cold flash    the same plus 5 wait states (168 MHz) for every distinct 16-byte flash line the
                call executes from: the worst case of an empty ART instruction cache
The budget is 20 us at 168 MHz (3360 cycles) unless BUDGET_US gives another.
"""
import collections
import re
import statistics
import subprocess
import sys

BUDGET_CYCLES = 3360
REFILL = 3
FLASH_WAIT_STATES = 5
ART_LINE_BYTES = 16

LOADS_STORES = re.compile(r"^(ldr|str)(b|h|sb|sh|ex|exb|exh|t|bt|ht)?$")
LOAD_STORE_MULTI = re.compile(r"^(ldm|stm|push|pop)")
FP_MULTI = re.compile(r"^(vldm|vstm|vpush|vpop)")
BRANCHES = re.compile(r"^(b|bl|bx|blx|cbz|cbnz|tbb|tbh)$")
COND = ("eq", "ne", "cs", "cc", "hs", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt", "gt", "le", "al")


def run(*cmd):
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def disassemble(elf):
    """address -> (mnemonic, operands, size) and the sorted function symbols."""
    insns = {}
    for line in run("arm-none-eabi-objdump", "-d", "--no-show-raw-insn", elf).splitlines():
        m = re.match(r"^\s+([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
        if m:
            insns[int(m.group(1), 16)] = [m.group(2), m.group(3).split(";")[0].strip(), 0]
    addrs = sorted(insns)
    for a, b in zip(addrs, addrs[1:]):
        insns[a][2] = b - a
    funcs = []
    for line in run("arm-none-eabi-nm", "-n", elf).splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1] in "Tt":
            funcs.append((int(parts[0], 16) & ~1, parts[2]))
    return insns, funcs


KNOWN = {"b", "bl", "bx", "blx", "mov", "mvn", "add", "adc", "sub", "sbc", "rsb", "and", "orr", "eor",
         "bic", "lsl", "lsr", "asr", "ror", "mul", "mla", "mls", "ldr", "ldrb", "ldrh", "ldrsb", "ldrsh",
         "ldrd", "str", "strb", "strh", "strd", "ldm", "stm", "push", "pop", "vldr", "vstr", "vmov",
         "vadd", "vsub", "vmul", "vdiv", "vsqrt", "vmla", "vmls", "vfma", "vfms", "vneg", "vabs",
         "vcmp", "vcmpe", "vcvt", "vmrs", "cmp", "cmn", "tst", "teq", "sdiv", "udiv", "ubfx", "sbfx"}


def base_mnemonic(m):
    """The instruction without width, condition and flag-setting suffixes: bne.n -> b."""
    m = m.split(".")[0]
    if m in KNOWN:
        return m
    if re.match(r"^it[te]*$", m):
        return "it"
    for cond in COND:
        if m.endswith(cond) and m[:-2] in KNOWN:
            return m[:-2]
    if m.endswith("s") and m[:-1] in KNOWN:
        return m[:-1]
    return m


def register_count(operands):
    regs = re.search(r"\{([^}]*)\}", operands)
    if not regs:
        return 1
    n = 0
    for item in regs.group(1).split(","):
        item = item.strip()
        width = 2 if item.startswith("d") else 1
        if "-" in item:
            lo, hi = item.split("-")
            n += width * (int(hi.strip()[1:]) - int(lo[1:]) + 1)
        elif item:
            n += width
    return n


def cycles(mnemonic, operands, taken):
    m = base_mnemonic(mnemonic)
    if FP_MULTI.match(m) or LOAD_STORE_MULTI.match(m):
        writes_pc = "pc" in operands and (m.startswith("pop") or m.startswith("ldm"))
        return 1 + register_count(operands) + (REFILL if writes_pc else 0)
    if m in ("ldrd", "strd"):
        return 3
    if LOADS_STORES.match(m):
        return 2 + (REFILL if operands.startswith("pc") else 0)
    if m in ("vldr", "vstr"):
        return 2
    if m in ("vdiv", "vsqrt"):
        return 14
    if m in ("vmla", "vmls", "vnmla", "vnmls", "vfma", "vfms", "vfnma", "vfnms"):
        return 3
    if m in ("sdiv", "udiv"):
        return 12
    if m in ("mla", "mls"):
        return 2
    if BRANCHES.match(m):
        return 1 + (REFILL if taken else 0)
    if operands.startswith("pc,") or operands == "pc":
        return 1 + REFILL
    return 1


def calls_in_log(path, entry, returns):
    """Lists of executed addresses, one per call of the function at entry."""
    pc_re = re.compile(r"\[[0-9a-f]+/([0-9a-f]+)/")
    calls, current = [], None
    with open(path, errors="replace") as log:
        for line in log:
            m = pc_re.search(line)
            if not m:
                continue
            pc = int(m.group(1), 16)
            if current is None:
                if pc == entry:
                    current = [pc]
            elif pc in returns:
                calls.append(current + [pc])  # the return address closes the call
                current = None
            else:
                current.append(pc)
    return calls


def function_of(funcs, pc):
    name = "?"
    for addr, fname in funcs:
        if addr > pc:
            break
        name = fname
    return name


def measure(call, insns):
    total = cold = 0
    lines = set()
    for pc, next_pc in zip(call, call[1:]):
        mnemonic, operands, size = insns.get(pc, ("?", "", 2))
        total += cycles(mnemonic, operands, next_pc != pc + size)
        lines.add(pc // ART_LINE_BYTES)
    cold = total + FLASH_WAIT_STATES * len(lines)
    return len(call) - 1, total, cold, len(lines)


def main(argv):
    if len(argv) not in (3, 4, 5, 6) or (len(argv) >= 5 and argv[4] not in ("warm", "cold", "report")):
        print(__doc__, file=sys.stderr)
        return 2
    elf, log = argv[1], argv[2]
    func = argv[3] if len(argv) >= 4 else "tsc_reg_step"
    check = argv[4] if len(argv) >= 5 else "warm"
    try:
        budget_us = float(argv[5]) if len(argv) == 6 else BUDGET_CYCLES / 168.0
    except ValueError:
        print(f"regcost: BUDGET_US '{argv[5]}' is not a number", file=sys.stderr)
        return 2
    budget = budget_us * 168.0
    insns, funcs = disassemble(elf)
    entry = next((a for a, n in funcs if n == func), None)
    if entry is None:
        print(f"regcost: no {func} in the image", file=sys.stderr)
        return 1
    returns = {a + s for a, (mn, op, s) in insns.items()
               if base_mnemonic(mn) == "bl" and op.endswith(f"<{func}>")}
    calls = calls_in_log(log, entry, returns)
    if not calls:
        print(f"regcost: no complete call of {func} in the trace", file=sys.stderr)
        return 1
    rows = [measure(c, insns) for c in calls]
    n_insn = [r[0] for r in rows]
    n_cyc = [r[1] for r in rows]
    n_cold = [r[2] for r in rows]
    worst = max(range(len(rows)), key=lambda i: rows[i][1])
    by_func = collections.Counter(function_of(funcs, pc) for pc in calls[worst][:-1])
    print(f"bench-mcu-reg: {func} on the Cortex-M4F build ({elf}), {len(calls)} calls traced by QEMU")
    print(f"  instructions: min {min(n_insn)}, median {statistics.median(n_insn):.0f}, "
          f"mean {statistics.mean(n_insn):.0f}, max {max(n_insn)}")
    print(f"  estimated cycles (zero wait states): min {min(n_cyc)}, median {statistics.median(n_cyc):.0f}, "
          f"mean {statistics.mean(n_cyc):.0f}, max {max(n_cyc)}")
    print(f"  with a cold ART cache (5 wait states per 16-byte line, up to {max(r[3] for r in rows)} lines): "
          f"max {max(n_cold)}")
    print(f"  budget {budget_us:g} us at 168 MHz = {budget:.0f} cycles: median {statistics.median(n_cyc) / budget:.2f}x, "
          f"worst estimate {max(n_cyc) / budget:.2f}x of it ({max(n_cyc) / 168.0:.1f} us), "
          f"cold worst {max(n_cold) / budget:.2f}x ({max(n_cold) / 168.0:.1f} us)")
    print("  worst call, instructions by function: " +
          ", ".join(f"{name} {count}" for name, count in by_func.most_common()))
    worst = {"warm": max(n_cyc), "cold": max(n_cold), "report": 0}[check]
    return 0 if worst <= budget else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
