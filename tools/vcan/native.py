"""Run one command on vcan buses of this very kernel (no VM).

By default the buses live in a private network namespace (`unshare --net`, root only):
concurrent runs cannot see each other's vcan0, and the buses vanish with the command.
Without one (--no-netns, or unshare refused) the buses are created in the current
namespace and deleted afterwards; buses that already existed are used and left alone.
"""

from __future__ import annotations

import os
import secrets
import shlex
import signal
import subprocess
import sys
from collections.abc import Mapping, Sequence

EXIT_TIMEOUT = 124
EXIT_RUNNER = 125


def _quiet_run(argv: Sequence[str]) -> bool:
    try:
        return (
            subprocess.run(
                argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
            ).returncode
            == 0
        )
    except OSError:
        return False


def probe() -> str | None:
    """'netns' when vcan can be created in a private namespace, 'host' when only in the
    current one, None when this kernel (or this user) cannot create vcan links."""
    if _quiet_run(["unshare", "--net", "--", "ip", "link", "add", "dev", "vcan0", "type", "vcan"]):
        return "netns"
    name = "vcanprobe%s" % secrets.token_hex(2)
    if _quiet_run(["ip", "link", "add", "dev", name, "type", "vcan"]):
        _quiet_run(["ip", "link", "delete", "dev", name])
        return "host"
    return None


def _say(msg: str) -> None:
    sys.stderr.write("vcan-run: %s\n" % msg)
    sys.stderr.flush()


def _ip(*args: str) -> tuple[int, str]:
    r = subprocess.run(["ip"] + list(args), stdin=subprocess.DEVNULL, capture_output=True, text=True)
    return r.returncode, r.stderr.strip()


def _link_exists(name: str) -> bool:
    return os.path.exists("/sys/class/net/%s" % name)


def _signal_status(rc: int) -> int:
    return 128 - rc if rc < 0 else rc


def _kill(proc: subprocess.Popen[bytes], own_group: bool, sig: int) -> None:
    try:
        if own_group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
    except ProcessLookupError:
        pass


def _wait(proc: subprocess.Popen[bytes], timeout_s: float, own_group: bool) -> int:
    """The command's exit status; on timeout it (and its group) is killed: 124. If we are
    interrupted or terminated meanwhile, the command gets SIGTERM (1 s), then SIGKILL."""
    try:
        return _signal_status(proc.wait(timeout=timeout_s))
    except subprocess.TimeoutExpired:
        _say("timeout: the command did not finish within %g s; killed" % timeout_s)
        _kill(proc, own_group, signal.SIGKILL)
        proc.wait()
        return EXIT_TIMEOUT
    except BaseException:
        _kill(proc, own_group, signal.SIGTERM)
        try:
            proc.wait(timeout=1)
        except subprocess.TimeoutExpired:
            _kill(proc, own_group, signal.SIGKILL)
            proc.wait()
        raise


def _spawn(argv: Sequence[str], env: Mapping[str, str]) -> tuple[subprocess.Popen[bytes] | None, bool]:
    """Start argv; in its own process group (so a timeout ends its children too) unless
    stdin is a terminal, where that would stop an interactive command (SIGTTIN)."""
    own_group = not os.isatty(0)
    try:
        proc = subprocess.Popen(argv, env=env, preexec_fn=os.setpgrp if own_group else None)
    except FileNotFoundError:
        _say("%s: command not found" % argv[0])
        return None, own_group
    except PermissionError:
        _say("%s: permission denied" % argv[0])
        return None, own_group
    return proc, own_group


def run(argv: Sequence[str], buses: Sequence[str], txqueuelen: int, timeout_s: float, use_netns: bool) -> int:
    """Run argv on fresh vcan buses of this kernel; its exit status (124 timeout, 125 setup failed)."""
    env = dict(os.environ, VCAN_RUN_MODE="native")
    if use_netns:
        setup = (
            "ip link set lo up || exit 125\n"
            "for b in %s; do\n"
            '  ip link add dev "$b" type vcan && ip link set "$b" txqueuelen %d up'
            ' || { echo "vcan-run: cannot create $b" >&2; exit 125; }\n'
            "done\n"
            'exec "$@"\n'
        ) % (" ".join(shlex.quote(b) for b in buses), txqueuelen)
        proc, own_group = _spawn(["unshare", "--net", "--", "/bin/sh", "-c", setup, "vcan-run"] + list(argv), env)
        return EXIT_RUNNER if proc is None else _wait(proc, timeout_s, own_group)
    created = []
    try:
        for b in buses:
            if _link_exists(b):
                _say("%s already exists: using it as it is" % b)
                continue
            rc, err = _ip("link", "add", "dev", b, "type", "vcan")
            if rc != 0:
                _say("ip link add dev %s type vcan: %s" % (b, err))
                return EXIT_RUNNER
            created.append(b)
            rc, err = _ip("link", "set", b, "txqueuelen", str(txqueuelen), "up")
            if rc != 0:
                _say("ip link set %s up: %s" % (b, err))
                return EXIT_RUNNER
        proc, own_group = _spawn(list(argv), env)
        return 127 if proc is None else _wait(proc, timeout_s, own_group)
    finally:
        for b in created:
            _ip("link", "delete", "dev", b)
