"""The docs rules: links that resolve, a repository that refers to nothing outside it, product
wording, and each measured figure in one place.

    docs.py [--root DIR]

Over the Markdown files git tracks (or, outside a checkout, every *.md under the root):
  - every relative link `[text](path)` or `[text](path#anchor)` names a file or folder of the
    tree, and the anchor a heading of that file (GitHub's slugs);
  - no text file (Markdown, C, Python, make, shell) points outside the repository: to a shared
    folder beside it, a design document or its numbered sections, or the numbered entries of a
    tracker it does not carry (the patterns are OUTSIDE);
  - no lab-notebook wording in Markdown ("this session", "end-of-session", "this stop");
  - a measured figure (a number with four or more significant digits, such as 555.68, 13,686 or
    1.0013, or a ratio or percentage with two or more, such as 0.30x or 87.7 %) stands in one
    Markdown file only; the others link to it. Constants of the hardware
    and the wire format, which are not measured and cannot drift, are listed in CONSTANTS.
Exit 1 with one `file:line: ...` line per finding; 0 and a one-line summary otherwise.
Standard library only (it runs before `.venv` exists).
"""
import argparse
import re
import subprocess
import sys
from collections import defaultdict
from functools import lru_cache
from pathlib import Path
from typing import Dict, Iterator, List, Set, Tuple

# Numbers that are facts of the hardware, the wire format or the scenarios, not measurements.
CONSTANTS: Set[str] = {
    "2578.33", "0.002436916871363930",  # Kobuki encoder ticks per wheel turn, rad per tick
    "65.535", "65535", "32767",          # 16-bit wire ranges
    "115200",                            # the Kobuki's baud rate
    "10,000", "10000", "20,000", "30,000", "60000", "500000", "1,000", "10,000,000",  # counts chosen, not measured
    # Two unrelated measurements that happen to print alike (each has one home):
    "0.85",   # an MCU cycle ratio (firmware/README.md), a guest CPU ratio (tools/vcan/README.md)
    "2,000",  # random regulator targets (firmware/core), fuzzing exec/s (tests/fuzz)
}

# Spelled in pieces so that this file does not itself hold what it refuses.
OUTSIDE = re.compile("|".join([r"\.\./" + "shared", "DESIGN" + r"\.md", "DESIGN" + " section",
                               r"\b[Ii]ssue" + r"s? #?\d+\b"]))
NOTEBOOK = re.compile(r"\b(this session|end-of-session|this stop|last session)\b", re.IGNORECASE)
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
FIGURE = re.compile(r"(?<![\w.,/#-])(\d{1,3}(?:,\d{3})+(?:\.\d+)?|\d+\.\d+)( ?%|x\b)?(?![\w,]|\.\d)")
TEXT_SUFFIXES = {".md", ".c", ".h", ".py", ".mk", ".sh", ".dbc", ".txt", ".toml", ".ini"}
FENCE = re.compile(r"^\s*(```|~~~)")


def tracked(root: Path) -> List[Path]:
    try:
        out = subprocess.run(["git", "-C", str(root), "ls-files", "-z"], capture_output=True,
                             check=True).stdout.decode()
        files = [root / f for f in out.split("\0") if f]
    except (OSError, subprocess.CalledProcessError):
        files = [p for p in root.rglob("*") if p.is_file()]
    skip = ("tests/fuzz/corpus/", "tests/fuzz/regressions/", ".venv/", "build/", "out/")
    return [p for p in files if p.is_file() and not str(p.relative_to(root)).startswith(skip)]


def slug(heading: str) -> str:
    s = re.sub(r"[`*]|\[([^\]]*)\]\([^)]*\)", lambda m: m.group(1) or "", heading.strip().lower())
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def prose_lines(text: str) -> Iterator[Tuple[int, str, bool]]:
    """(line number, line, inside a code block)."""
    fenced = False
    for n, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        yield n, line, fenced


@lru_cache(maxsize=None)
def anchors(path: Path) -> Set[str]:
    seen: Dict[str, int] = defaultdict(int)
    out = set()
    for _, line, fenced in prose_lines(path.read_text(errors="replace")):
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m and not fenced:
            s = slug(m.group(1))
            out.add(s if seen[s] == 0 else f"{s}-{seen[s]}")
            seen[s] += 1
    return out


def check(root: Path) -> Tuple[List[str], int]:
    findings: List[str] = []
    files = tracked(root)
    docs = [p for p in files if p.suffix == ".md"]
    figures: Dict[str, List[str]] = defaultdict(list)
    for p in files:
        if p.suffix not in TEXT_SUFFIXES:
            continue
        rel = p.relative_to(root)
        text = p.read_text(errors="replace")
        for n, line in enumerate(text.splitlines(), 1):
            if OUTSIDE.search(line):
                findings.append(f"{rel}:{n}: refers outside the repository: {OUTSIDE.search(line).group(0)!r}")
            if p.suffix == ".md" and NOTEBOOK.search(line):
                findings.append(f"{rel}:{n}: lab-notebook wording {NOTEBOOK.search(line).group(0)!r}")
    for p in docs:
        rel = p.relative_to(root)
        for n, line, fenced in prose_lines(p.read_text(errors="replace")):
            for target in ([] if fenced else LINK.findall(line)):
                if re.match(r"^[a-z]+:", target) or target == "#":
                    continue
                path_part, _, anchor = target.partition("#")
                dest = (p.parent / path_part).resolve() if path_part else p.resolve()
                if not dest.exists():
                    findings.append(f"{rel}:{n}: link to {target}: no such file")
                elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                    findings.append(f"{rel}:{n}: link to {target}: no heading '#{anchor}' in "
                                    f"{dest.relative_to(root.resolve())}")
            for m in FIGURE.finditer(re.sub(r"\]\([^)]*\)", "]", line)):
                tok, ratio = m.group(1), m.group(2) is not None
                digits = re.sub(r"\D", "", tok).lstrip("0")  # significant as written
                if (len(digits) >= 4 or ratio and len(digits) >= 2) and tok not in CONSTANTS:
                    figures[tok].append(f"{rel}:{n}")
    for tok, places in sorted(figures.items()):
        homes = sorted({pl.rsplit(":", 1)[0] for pl in places})
        if len(homes) > 1:
            findings.append(f"{places[-1]}: figure {tok} stands in {len(homes)} files ({', '.join(homes)}): "
                            "keep it where it is measured and link there")
    return findings, len(docs)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[2])
    args = ap.parse_args()
    findings, n_docs = check(args.root.resolve())
    for f in findings:
        print(f, file=sys.stderr)
    if findings:
        print(f"lint-docs: {len(findings)} findings", file=sys.stderr)
        return 1
    print(f"lint-docs: {n_docs} Markdown files: links resolve, nothing outside, each figure in one place")
    return 0


if __name__ == "__main__":
    sys.exit(main())
