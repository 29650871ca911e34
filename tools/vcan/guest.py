"""Run one command inside a QEMU guest that has SocketCAN (tools/vcan/README.md says how and why).

Per run, a private directory (under $TMPDIR or /tmp) holds what the guest reads and
writes: guest.conf and cmd.sh (shell-quoted here), rw.list, the exit status, the serial
console log and the unix sockets QEMU's virtio-serial ports connect to. The command's
stdout and stderr stream back over the `out` and `err` ports; the host's stdin goes
over `in`; `ctl` carries "start" and "status N", to which the host answers "ack" once
both streams' end markers (a per-run nonce) have arrived, so no byte is lost when the
guest powers off.
"""

from __future__ import annotations

import os
import secrets
import select
import shlex
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from cache import Image

PORTS = ("out", "err", "in", "ctl")
GUEST_EXTRA_ENV = {"PYTHONDONTWRITEBYTECODE": "1", "VCAN_RUN_MODE": "vm"}
EXIT_TIMEOUT = 124
EXIT_RUNNER = 125


class Options:
    """What the caller chose (see tools/vcan-run --help)."""

    def __init__(
        self,
        buses: list[str],
        rw_dirs: list[str],
        smp: int,
        mem_mb: int,
        timeout_s: float,
        verbose: bool,
        forward_stdin: bool,
        keep: bool,
        txqueuelen: int,
        slcan_port: int | None = None,
    ) -> None:
        self.buses = buses
        self.rw_dirs = rw_dirs
        self.smp = smp
        self.mem_mb = mem_mb
        self.timeout_s = timeout_s
        self.verbose = verbose
        self.forward_stdin = forward_stdin
        self.keep = keep
        self.txqueuelen = txqueuelen
        self.slcan_port = slcan_port


def _say(msg: str) -> None:
    sys.stderr.write("vcan-run: %s\n" % msg)
    sys.stderr.flush()


def _q(value: str | bytes) -> bytes:
    """Shell single-quoting for bytes (environment values need not be UTF-8)."""
    if isinstance(value, str):
        value = os.fsencode(value)
    return b"'" + value.replace(b"'", b"'\\''") + b"'"


def command_script(argv: Sequence[str], cwd: str, env: Mapping[bytes, bytes]) -> bytes:
    """cmd.sh, run by the host's /bin/sh inside the guest: enter cwd, then exec the
    command with exactly `env` (env -i) and the caller's umask."""
    umask = os.umask(0)
    os.umask(umask)
    assigns = b" ".join(_q(k + b"=" + v) for k, v in env.items())
    if "=" in argv[0]:  # env would take it for an assignment: let a shell exec it (such
        # a shell drops variables whose names are not identifiers, e.g. BASH_FUNC_f%%)
        run = b"exec /usr/bin/env -i " + assigns + b" /bin/sh -c 'exec \"$@\"' vcan-run "
    else:
        run = b"exec /usr/bin/env -i " + assigns + b" "
    cd_fail = (
        b"vcan-run: cannot enter "
        + _q(cwd).replace(b'"', b'\\"')
        + b" in the guest (host /tmp is not shared; use --rw)"
    )
    return b"\n".join(
        [
            b"exec 3<&-",
            b"umask %04o" % umask,
            b"cd " + _q(cwd) + b' 2>/dev/null || { echo "' + cd_fail + b'" >&2; exit 125; }',
            run + b" ".join(_q(a) for a in argv),
            b"",
        ]
    )


def guest_env(rw_dirs: Sequence[str]) -> dict[bytes, bytes]:
    """The caller's environment plus GUEST_EXTRA_ENV. TMPDIR is kept only when it lies in
    a --rw export; anything else is read-only or absent in the guest, so it becomes /tmp."""
    env = dict(os.environb)
    for k, v in GUEST_EXTRA_ENV.items():
        env[k.encode()] = v.encode()
    tmpdir = env.get(b"TMPDIR")
    if tmpdir is not None:
        real = os.path.realpath(tmpdir)
        if not any(real == d or real.startswith(d + b"/") for d in map(os.fsencode, rw_dirs)):
            env[b"TMPDIR"] = b"/tmp"
    return env


def _write(path: str, data: str | bytes) -> None:
    with open(path, "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


def _run_dir() -> str:
    base = os.environ.get("TMPDIR") or "/tmp"
    if len(base) > 60 or not os.path.isdir(base):  # unix socket paths are short
        base = "/tmp"
    return tempfile.mkdtemp(prefix="vcan-run.", dir=base)


def _opt(path: str) -> str:
    """A path inside a QEMU -option value (commas are doubled)."""
    return path.replace(",", ",,")


def qemu_argv(image: Image, rundir: str, opts: Options) -> list[str]:
    """The QEMU command line: TCG (a KVM boot hung on the build machines), no default
    devices, serial console to a file, 9p exports, one virtio-serial port per stream."""
    sm = "passthrough" if os.geteuid() == 0 else "none"  # passthrough needs root to chown
    argv = [
        "qemu-system-x86_64",
        "-nodefaults",
        "-no-user-config",
        "-display",
        "none",
        "-accel",
        "tcg,thread=multi" if opts.smp > 1 else "tcg",
        "-cpu",
        "max",
        "-smp",
        str(opts.smp),
        "-m",
        str(opts.mem_mb),
        "-no-reboot",
        "-kernel",
        image.kernel,
        "-initrd",
        _opt(image.initrd),
        # tsc=reliable: TCG's TSC follows the host clock on every vCPU, but the
        # clocksource watchdog calls it unstable with -smp 2 and falls back to HPET,
        # whose every read is an emulated MMIO access (measured: up to 2x slower).
        "-append",
        "console=ttyS0 quiet loglevel=3 panic=-1 mitigations=off tsc=reliable",
        "-chardev",
        "file,id=con,path=%s" % _opt(os.path.join(rundir, "console.log")),
        "-serial",
        "chardev:con",
        "-virtfs",
        "local,path=/,mount_tag=hostroot,security_model=%s,readonly=on,multidevs=remap" % sm,
        "-virtfs",
        "local,path=%s,mount_tag=vcanctl,security_model=%s" % (_opt(rundir), sm),
        "-device",
        "virtio-serial-pci,id=vs",
    ]
    for i, d in enumerate(opts.rw_dirs):
        argv += ["-virtfs", "local,path=%s,mount_tag=rw%d,security_model=%s,multidevs=remap" % (_opt(d), i, sm)]
    if opts.slcan_port is not None:
        # The guest's second UART (ttyS1) on a TCP server here; init.sh puts slcand on it.
        argv += [
            "-chardev",
            "socket,id=slcan,host=127.0.0.1,port=%d,server=on,wait=off,nodelay=on" % opts.slcan_port,
            "-serial",
            "chardev:slcan",
        ]
    for name in PORTS:
        argv += [
            "-chardev",
            "socket,id=c_%s,path=%s" % (name, _opt(os.path.join(rundir, name + ".sock"))),
            "-device",
            "virtserialport,bus=vs.0,chardev=c_%s,name=%s" % (name, name),
        ]
    return argv


class _EndFilter:
    """Passes a stream through, stripping the end marker; holds back only a tail that
    could be the marker's beginning (the marker starts with a NUL, so text never waits)."""

    def __init__(self, marker: bytes) -> None:
        self.marker = marker
        self.held = b""
        self.done = False

    def feed(self, data: bytes) -> bytes:
        """What of `data` (after what was held back) can be passed on now."""
        buf = self.held + data
        if buf.endswith(self.marker):
            self.done = True
            self.held = b""
            return buf[: -len(self.marker)]
        keep = 0
        for n in range(min(len(buf), len(self.marker) - 1), 0, -1):
            if self.marker.startswith(buf[-n:]):
                keep = n
                break
        self.held = buf[len(buf) - keep :]
        return buf[: len(buf) - keep]

    def flush(self) -> bytes:
        """What is still held back (the stream ended without its marker)."""
        data, self.held = self.held, b""
        return data


def _write_all(fd: int, data: bytes) -> bool:
    """Write everything to fd; False when the reader is gone (EPIPE)."""
    while data:
        try:
            n = os.write(fd, data)
        except BlockingIOError:
            select.select([], [fd], [])
            continue
        except BrokenPipeError:
            return False
        data = data[n:]
    return True


class _Relay:
    """The host side of the four ports, driven by one select loop."""

    def __init__(self, rundir: str, marker: bytes, forward_stdin: bool) -> None:
        try:
            os.fstat(sys.stdin.fileno())
        except (OSError, ValueError, AttributeError):  # stdin closed: nothing to forward
            forward_stdin = False
        self.listeners: dict[socket.socket, str] = {}
        for name in PORTS:
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.bind(os.path.join(rundir, name + ".sock"))
            s.listen(1)
            self.listeners[s] = name
        self.conns: dict[str, socket.socket] = {}
        self.filters = {"out": _EndFilter(marker), "err": _EndFilter(marker)}
        self.sinks = {"out": sys.stdout.fileno(), "err": sys.stderr.fileno()}
        self.forward_stdin = forward_stdin
        self.stdin_open = forward_stdin
        self.pending_in = b""
        self.half_closed: list[socket.socket] = []
        self.ctl_buf = b""
        self.started_at: float | None = None
        self.status: int | None = None
        self.acked = False

    def close(self) -> None:
        """Close every socket of the relay."""
        for s in list(self.listeners) + list(self.conns.values()) + self.half_closed:
            s.close()

    def finished(self) -> bool:
        """The guest acked, or reported its status with both streams ended."""
        return self.acked or (self.status is not None and self._streams_done())

    def _streams_done(self) -> bool:
        return all(f.done for f in self.filters.values())

    def step(self, timeout: float) -> None:
        """One select round (at most `timeout` s): accept, relay, forward stdin."""
        rd: list[socket.socket | int] = [*self.listeners, *(c for n, c in self.conns.items() if n != "in")]
        wr = []
        if "in" in self.conns:
            if self.pending_in:
                wr.append(self.conns["in"])
            elif self.stdin_open:
                rd.append(sys.stdin.fileno())
        r, w, _ = select.select(rd, wr, [], timeout)
        for s in r:
            if s in self.listeners:
                self._accept(s)
            elif not isinstance(s, socket.socket):  # the one plain fd: stdin
                self._read_stdin()
            else:
                self._read(s)
        if w:
            self._write_in()

    def drain(self) -> None:
        """After QEMU is gone: take what is still buffered in the sockets."""
        for name, c in list(self.conns.items()):
            if name == "in":
                continue
            c.setblocking(False)
            while True:
                try:
                    data = c.recv(65536)
                except (BlockingIOError, OSError):
                    break
                if not data:
                    break
                self._deliver(name, data)
        for name, f in self.filters.items():
            self._emit(name, f.flush())

    def _accept(self, listener: socket.socket) -> None:
        name = self.listeners.pop(listener)
        conn, _ = listener.accept()
        listener.close()
        conn.setblocking(False)
        self.conns[name] = conn
        if name == "in" and not self.forward_stdin:
            self._close_in()

    def _read(self, conn: socket.socket) -> None:
        name = next(n for n, c in self.conns.items() if c is conn)
        try:
            data = conn.recv(65536)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if not data:
            del self.conns[name]
            conn.close()
            return
        self._deliver(name, data)

    def _deliver(self, name: str, data: bytes) -> None:
        if name == "ctl":
            self.ctl_buf += data
            while b"\n" in self.ctl_buf:
                line, self.ctl_buf = self.ctl_buf.split(b"\n", 1)
                self._control(line.decode(errors="replace").split())
        else:
            self._emit(name, self.filters[name].feed(data))
        self._maybe_ack()

    def _emit(self, name: str, data: bytes) -> None:
        """To our stdout/stderr; once a reader has gone, the rest is dropped (the guest
        command is not told, unlike a native SIGPIPE)."""
        if name in self.sinks and not _write_all(self.sinks[name], data):
            del self.sinks[name]

    def _control(self, words: list[str]) -> None:
        if words == ["start"]:
            self.started_at = time.monotonic()
        elif len(words) == 2 and words[0] == "status" and words[1].isdigit():
            self.status = int(words[1])

    def _maybe_ack(self) -> None:
        if self.status is not None and self._streams_done() and not self.acked and "ctl" in self.conns:
            try:
                self.conns["ctl"].send(b"ack\n")
            except OSError:
                pass
            self.acked = True

    def _read_stdin(self) -> None:
        try:
            data = os.read(sys.stdin.fileno(), 65536)
        except OSError:
            data = b""
        if data:
            self.pending_in = data
            self._write_in()
        else:
            self._close_in()

    def _write_in(self) -> None:
        try:
            n = self.conns["in"].send(self.pending_in)
        except BlockingIOError:
            return
        except OSError:  # the guest side went away: stop forwarding
            self.pending_in = b""
            self._close_in()
            return
        self.pending_in = self.pending_in[n:]

    def _close_in(self) -> None:
        """End of stdin. A half-close: QEMU then reads what is still queued and passes
        the EOF on (closing outright makes it drop unread data)."""
        self.stdin_open = False
        conn = self.conns.pop("in", None)
        if conn:
            try:
                conn.shutdown(socket.SHUT_WR)
            except OSError:
                pass
            self.half_closed.append(conn)


def _console_tail(rundir: str, lines: int = 15) -> str:
    try:
        with open(os.path.join(rundir, "console.log"), errors="replace") as f:
            text = f.read().splitlines()
    except OSError:
        return ""
    return "\n".join("  | " + line for line in text[-lines:])


def _read(path: str) -> str | None:
    try:
        with open(path, errors="replace") as f:
            return f.read().strip()
    except OSError:
        return None


def run(image: Image, argv: Sequence[str], opts: Options) -> int:
    """Boot the guest, run argv there, return its exit status (124 on timeout, 125 when
    the guest itself failed)."""
    t0 = time.monotonic()
    rundir = _run_dir()
    marker = b"\x00vcan-run-end:" + secrets.token_hex(16).encode()
    conf = [
        "BUSES=%s" % shlex.quote(" ".join(opts.buses)),
        "TXQUEUELEN=%d" % opts.txqueuelen,
        "ROOT_CACHE=cache=loose",  # read-only: page cache is safe, imports 2x faster
        "FORWARD_STDIN=%d" % (1 if opts.forward_stdin else 0),
        "SLCAN_TTY=%s" % ("/dev/ttyS1" if opts.slcan_port is not None else ""),
        "GUEST_HOSTNAME=%s" % shlex.quote(socket.gethostname()),
        "NONCE=%s" % shlex.quote(marker.decode()[1:]),
    ]
    _write(os.path.join(rundir, "guest.conf"), "\n".join(conf) + "\n")
    _write(os.path.join(rundir, "rw.list"), "".join("rw%d %s\n" % (i, d) for i, d in enumerate(opts.rw_dirs)))
    _write(os.path.join(rundir, "cmd.sh"), command_script(argv, os.getcwd(), guest_env(opts.rw_dirs)))
    relay = _Relay(rundir, marker, opts.forward_stdin)
    qlog = open(os.path.join(rundir, "qemu.log"), "wb")
    proc = None
    try:
        try:  # own session: a terminal's ^C reaches only us, and we end QEMU
            proc = subprocess.Popen(
                qemu_argv(image, rundir, opts),
                stdin=subprocess.DEVNULL,
                stdout=qlog,
                stderr=qlog,
                start_new_session=True,
            )
        except FileNotFoundError:
            _say("qemu-system-x86_64 not found (make deps installs qemu-system-x86)")
            return EXIT_RUNNER
        deadline = t0 + opts.timeout_s
        while proc.poll() is None and not relay.finished():
            left = deadline - time.monotonic()
            if left <= 0:
                break
            relay.step(min(left, 0.2))
        if relay.finished():
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        timed_out = not relay.finished() and proc.poll() is None
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        relay.drain()
        return _outcome(relay, rundir, opts, timed_out, t0)
    finally:
        if proc and proc.poll() is None:
            proc.kill()
            proc.wait()
        relay.close()
        qlog.close()
        if opts.verbose:
            _say("guest console:\n" + _console_tail(rundir, 200))
        if opts.keep:
            _say("kept run directory %s" % rundir)
        else:
            shutil.rmtree(rundir, ignore_errors=True)


def _outcome(relay: _Relay, rundir: str, opts: Options, timed_out: bool, t0: float) -> int:
    status = relay.status
    if status is None:
        s = _read(os.path.join(rundir, "status"))
        status = int(s) if s and s.isdigit() else None
    if timed_out:
        if relay.started_at is None:
            _say(
                "timeout: the guest did not reach the command within %g s; guest killed\n%s"
                % (opts.timeout_s, _console_tail(rundir))
            )
        else:
            _say("timeout: the command did not finish within %g s; guest killed" % opts.timeout_s)
        return EXIT_TIMEOUT
    if status is None:
        why = (
            _read(os.path.join(rundir, "error"))
            or _read(os.path.join(rundir, "qemu.log"))
            or "the guest stopped without reporting a status"
        )
        _say("guest failed: %s\n%s" % (why, _console_tail(rundir)))
        return EXIT_RUNNER
    if opts.verbose and relay.started_at is not None:
        _say("boot to command %.2f s, command %.2f s" % (relay.started_at - t0, time.monotonic() - relay.started_at))
    return status
