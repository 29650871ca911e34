"""tsc-key: fleet keys. `generate FILE` writes a new random key (64 hex digits, mode 0600);
`provision --node N --key-file FILE --out PAGE.bin` writes the key page of robot N for its
microcontroller's flash (firmware/port/mcu/README.md): its derived keys only, never the
fleet key, so a robot's flash holds nothing that commands another robot.

Page layout (120 bytes): "TSCK", version 1, node id, two zero bytes, K_host, K_robot,
K_cmd(node) (32 bytes each), then the unkeyed BLAKE2b-128 of the 104 bytes before it (the
robot checks it with the BLAKE2b it already has).
"""

from __future__ import annotations

import argparse
import hashlib
import struct
import sys
from collections.abc import Sequence
from pathlib import Path

from . import cli, sec

PAGE_MAGIC = b"TSCK"
PAGE_VERSION = 1
PAGE_LEN = 120


def key_page(fleet: bytes, node: int) -> bytes:
    """The provisioning page of robot `node` (1..127)."""
    if not 1 <= node <= 127:
        raise ValueError(f"node id {node} outside 1..127")
    k = sec.derive(fleet, node)
    body = PAGE_MAGIC + struct.pack("<BBH", PAGE_VERSION, node, 0) + k.host + k.robot + k.cmd
    return body + hashlib.blake2b(body, digest_size=16).digest()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tsc-key", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    gen = sub.add_parser("generate", help="write a new random fleet key")
    gen.add_argument("file", metavar="FILE")
    prov = sub.add_parser("provision", help="write robot N's key page for its flash")
    prov.add_argument("--node", type=int, required=True, metavar="N")
    prov.add_argument("--key-file", required=True, metavar="FILE")
    prov.add_argument("--out", required=True, metavar="PAGE.bin")
    ns = parser.parse_args(argv)
    if ns.command == "generate":
        try:
            sec.generate_key(ns.file)
        except FileExistsError:
            cli.die(f"{ns.file}: exists; a fleet key is never overwritten", 1)
        except OSError as err:
            cli.die(f"{ns.file}: {err.strerror or err}", 1)
        print(f"tsc-key: new fleet key in {ns.file}", file=sys.stderr)
        return 0
    try:
        page = key_page(sec.load_key(ns.key_file), ns.node)
    except (OSError, sec.KeyError_, ValueError) as err:
        cli.die(str(err), 2)
    Path(ns.out).write_bytes(page)
    print(f"tsc-key: key page of robot {ns.node} in {ns.out} ({len(page)} bytes)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
