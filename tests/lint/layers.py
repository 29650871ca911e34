"""The include rule: which part of the C code may include which, in one table, checked.

    layers.py [--root DIR] [-I DIR]...

Every `#include "..."` of every .c and .h under the product folders is resolved the way the
compiler resolves it (the including file's folder, then each -I folder in order) and its
edge, from the layer of the including file to the layer of the included one, must be in
ALLOWED. Headers are followed transitively: a file may reach, through the headers it
includes, only what its own layer may include (a dispatcher that includes a port header
which includes the node would pull in the regulator: refused). Exit 1 with one
`file:line: ...` line per forbidden edge or unresolvable include; 0 and a one-line summary
otherwise. Standard library only (it runs before `.venv` exists).
"""
import argparse
import re
import sys
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Set, Tuple

# Layer of a file: the longest matching path prefix (relative to the root).
LAYERS: Dict[str, str] = {
    "proto/": "proto",
    "build/gen/": "proto",            # the codec tables generated from proto/tsc.dbc
    "build/third_party/": "third-party",  # fetched by make deps (Monocypher)
    "firmware/core/tsc_types.h": "types",
    "firmware/core/": "core",
    "firmware/kobuki/": "kobuki",
    "firmware/port/": "port",
    "firmware/robot/": "robot",
    "firmware/sil/": "sil",
    "firmware/main/": "firmware-main",
    "host/opt/": "opt",
    "host/plan/": "plan",
    "host/traffic/": "traffic",
    "host/dispatch/": "dispatch",
    "host/sim/": "sim",
}

# Who may include whom (a layer always includes itself). An entry is a layer name or one
# file's path: host code may use the Linux SocketCAN edge, not the rest of the port.
ALLOWED: Dict[str, Set[str]] = {
    "third-party": set(),
    "proto": {"third-party"},         # the MAC backend (proto/tsc_mac_monocypher.c)
    "types": set(),
    "core": {"proto", "types"},
    "kobuki": set(),
    "port": {"core", "types", "proto"},
    "robot": {"core", "types", "kobuki", "port", "proto"},
    "sil": {"core", "types", "kobuki", "port", "robot", "proto"},
    "firmware-main": {"core", "types", "kobuki", "port", "robot", "sil", "proto"},
    "opt": {"types"},                # tsc_splitmix64, the one random generator
    "plan": {"opt", "firmware/port/linux/tsc_cli.h"},
    "traffic": set(),
    "dispatch": {"proto", "types", "opt", "plan", "traffic", "firmware/port/tsc_port.h",
                 "firmware/port/linux/tsc_can_linux.h", "firmware/port/linux/tsc_cli.h"},
    "sim": {"proto", "types", "opt", "plan", "traffic", "dispatch", "core", "kobuki", "port", "robot", "sil"},
}

SOURCE_DIRS = ("proto", "firmware", "host")
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"')


def layer_of(rel: str) -> Optional[str]:
    best = None
    for prefix, name in LAYERS.items():
        if rel.startswith(prefix) and (best is None or len(prefix) > len(best[0])):
            best = (prefix, name)
    return best[1] if best else None


def may_include(src_layer: str, target_rel: str) -> bool:
    target_layer = layer_of(target_rel)
    allowed = ALLOWED.get(src_layer, set())
    return target_layer == src_layer or target_layer in allowed or target_rel in allowed


def includes(path: Path) -> Iterable[Tuple[int, str]]:
    for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        m = INCLUDE.match(line)
        if m:
            yield n, m.group(1)


def resolve(root: Path, path: Path, name: str, dirs: List[Path]) -> Optional[Path]:
    for d in [path.parent] + dirs:
        cand = (d / name).resolve()
        if cand.is_file():
            try:
                cand.relative_to(root)
            except ValueError:
                return None
            return cand
    return None


def check(root: Path, dirs: List[Path], files: Optional[List[Path]] = None) -> Tuple[List[str], int]:
    """Returns (the violations as 'file:line: message' lines, the number of edges checked)."""
    root = root.resolve()
    if files is None:
        files = sorted(p for d in SOURCE_DIRS for p in (root / d).rglob("*") if p.suffix in (".c", ".h"))
    edges: Dict[Path, List[Tuple[int, Path]]] = {}
    errors: List[str] = []

    def edges_of(p: Path) -> List[Tuple[int, Path]]:
        if p not in edges:
            edges[p] = []
            for n, name in includes(p):
                target = resolve(root, p, name, dirs)
                if target is None:
                    errors.append(f"{p.relative_to(root)}:{n}: cannot resolve #include \"{name}\" "
                                  f"(searched its folder and {', '.join(str(d) for d in dirs)})")
                else:
                    edges[p].append((n, target))
        return edges[p]

    checked = 0
    for f in files:
        rel = str(f.resolve().relative_to(root))
        src_layer = layer_of(rel)
        if src_layer is None:
            continue
        for n, target in edges_of(f.resolve()):
            # Everything this include brings in, transitively, must be allowed to this file.
            seen: Set[Path] = set()
            stack = [(target, [str(target.relative_to(root))])]
            while stack:
                t, chain = stack.pop()
                if t in seen:
                    continue
                seen.add(t)
                checked += 1
                t_rel = str(t.relative_to(root))
                if not may_include(src_layer, t_rel):
                    via = f" (through {' -> '.join(chain[:-1])})" if len(chain) > 1 else ""
                    errors.append(f"{rel}:{n}: layer '{src_layer}' may not include {t_rel}, layer "
                                  f"'{layer_of(t_rel)}'{via}; allowed: {', '.join(sorted(ALLOWED.get(src_layer, set()))) or 'nothing'}")
                    continue
                for _, nxt in edges_of(t):
                    stack.append((nxt, chain + [str(nxt.relative_to(root))]))
    return sorted(set(errors)), checked


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--root", default=".", help="the repository (default: .)")
    ap.add_argument("-I", dest="dirs", action="append", default=[],
                    help="an include folder, as given to the compiler (relative to --root)")
    a = ap.parse_args(argv)
    root = Path(a.root)
    errors, checked = check(root, [(root / d).resolve() for d in a.dirs])
    for e in errors:
        print(e, file=sys.stderr)
    if errors:
        print(f"layers: {len(errors)} forbidden or unresolvable includes", file=sys.stderr)
        return 1
    print(f"layers: {checked} include edges (transitive) follow the rule")
    return 0


if __name__ == "__main__":
    sys.exit(main())
