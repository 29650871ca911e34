"""Self-tests of tools/vcan-run (run by `make test-vcan`).

The end-to-end runs each boot a guest (or run natively where this kernel has vcan), so
they are started together at import, two at a time, and each test waits for its own.
The first group checks the helpers directly, without a guest.
"""

import concurrent.futures
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RUN = os.path.join(REPO, "tools", "vcan-run")
HERE = "tests/vcan"
PY = os.path.join(REPO, ".venv", "bin", "python")
sys.path.insert(0, os.path.join(REPO, "tools", "vcan"))
import cache  # noqa: E402
import guest  # noqa: E402
import native  # noqa: E402

NATIVE = native.probe() is not None
MODE = "native" if NATIVE else "vm"
MODE_LINE = re.compile(r"^vcan-run: (native|vm) \(.*\)\n")
WEIRD = "two words\nnew line 'single' \"double\" $HOME `x` \\ é"
SCRATCH = os.path.join(REPO, "build", "tests", "vcan")


# --- helpers, no guest ---------------------------------------------------------------

def test_end_filter_strips_a_split_marker_and_holds_nothing_else():
    f = guest._EndFilter(b"\x00END")
    assert f.feed(b"hello\n") == b"hello\n"  # text is passed on at once
    assert f.feed(b"tail\x00E") == b"tail"  # a possible marker start waits
    assert not f.done
    assert f.feed(b"N") == b""
    assert f.feed(b"D") == b""
    assert f.done


def test_end_filter_releases_a_false_marker_start():
    f = guest._EndFilter(b"\x00END")
    assert f.feed(b"a\x00E") == b"a"
    assert f.feed(b"x") == b"\x00Ex"
    assert f.flush() == b"" and not f.done


def test_command_script_carries_argv_env_and_cwd_exactly(tmp_path):
    env = {b"A": WEIRD.encode(), b"PATH": os.environb[b"PATH"], b"NOT_UTF8": b"\xff\xfe",
           b"BASH_FUNC_f%%": b"() { :; }", b"LC_ALL": b"C.UTF-8"}  # LC_ALL: no locale coercion
    argv = [sys.executable, "-c", "import os, sys, json; print(json.dumps([os.getcwd(), sys.argv[1:], "
            "{k: v for k, v in os.environ.items()}], ensure_ascii=True))", WEIRD, "x=y", ""]
    script = tmp_path / "cmd.sh"
    script.write_bytes(guest.command_script(argv, str(tmp_path), env))
    r = subprocess.run("/bin/sh /proc/self/fd/3 3<" + str(script), shell=True, cwd="/",
                       capture_output=True)
    assert r.returncode == 0, r.stderr
    cwd, args, got_env = json.loads(r.stdout)
    assert cwd == str(tmp_path)
    assert args == [WEIRD, "x=y", ""]
    assert got_env.get("A") == WEIRD
    assert got_env.get("NOT_UTF8") == os.fsdecode(b"\xff\xfe")
    assert got_env.get("BASH_FUNC_f%%") == "() { :; }"
    assert set(got_env) == {k.decode() for k in env}


def test_guest_tmpdir_is_kept_only_inside_a_writable_export(monkeypatch):
    monkeypatch.setenv("TMPDIR", "/work/elsewhere")
    assert guest.guest_env([])[b"TMPDIR"] == b"/tmp"
    assert guest.guest_env(["/work"])[b"TMPDIR"] == b"/work/elsewhere"
    assert guest.guest_env(["/wo"])[b"TMPDIR"] == b"/tmp"
    assert guest.guest_env([])[b"PYTHONDONTWRITEBYTECODE"] == b"1"


def _runner_module():
    import importlib.machinery
    import importlib.util
    loader = importlib.machinery.SourceFileLoader("vcan_run_script", RUN)
    spec = importlib.util.spec_from_loader(loader.name, loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def test_a_cwd_under_a_guest_tmpfs_is_exported(monkeypatch, tmp_path):
    mod = _runner_module()
    monkeypatch.setattr(os, "getcwd", lambda: "/tmp/fresh-clone")
    assert mod.hidden_cwd() == ["/tmp/fresh-clone"]
    monkeypatch.setattr(os, "getcwd", lambda: "/tmp")
    assert mod.hidden_cwd() == []  # the guest's own /tmp: nothing to export
    monkeypatch.setattr(os, "getcwd", lambda: REPO if not REPO.startswith("/tmp/") else "/work")
    assert mod.hidden_cwd() == []


def test_command_script_refuses_a_missing_cwd(tmp_path):
    script = tmp_path / "cmd.sh"
    script.write_bytes(guest.command_script(["true"], str(tmp_path / "gone"), {}))
    r = subprocess.run("/bin/sh /proc/self/fd/3 3<" + str(script), shell=True, capture_output=True)
    assert r.returncode == 125 and b"cannot enter" in r.stderr


def _fake_ko(path, depends):
    path.write_bytes(b"\x7fELF junk\x00license=GPL\x00depends=" + depends.encode() + b"\x00name=x\x00")


def test_modules_are_ordered_after_their_dependencies(tmp_path):
    for name, deps in {"vcan": "can-dev", "can-dev": "", "can-raw": "can", "can": "",
                       "9p": "9pnet,netfs", "9pnet": "", "netfs": ""}.items():
        _fake_ko(tmp_path / (name + ".ko"), deps)
    index = cache._module_index(str(tmp_path))
    order = cache.order_modules(index, ["9p", "vcan", "can-raw"], ["can-gw"])
    assert order.index("9pnet") < order.index("9p") and order.index("netfs") < order.index("9p")
    assert order.index("can-dev") < order.index("vcan") and order.index("can") < order.index("can-raw")
    assert "can-gw" not in order and len(order) == len(set(order)) == 7
    with pytest.raises(cache.CacheError):
        cache.order_modules(index, ["can-bcm"], [])


def test_initramfs_is_a_valid_newc_archive(tmp_path):
    (tmp_path / "mods").mkdir()
    _fake_ko(tmp_path / "mods" / "vcan.ko", "")
    out = tmp_path / "initramfs.cpio"
    cache.write_initramfs(str(out), str(tmp_path / "mods"), ["vcan"], "#!/bin/busybox sh\n")
    listing = subprocess.run(["cpio", "-it", "--quiet"], stdin=open(out, "rb"), capture_output=True,
                             text=True, check=True).stdout.split()
    for name in ("init", "bin/busybox", "dev/console", "lib/modules/vcan.ko", "lib/modules/order"):
        assert name in listing
    assert out.stat().st_size % 512 == 0


def test_pvh_note_is_recognised():
    assert not cache.has_pvh_entry(b"\x7fELF\x02" + b"\x00" * 200)
    image = prepared_image()
    if image is None:
        pytest.skip("no prepared guest kernel")
    with open(image.kernel, "rb") as f:
        assert cache.has_pvh_entry(f.read())


def prepared_image():
    root = os.environ.get("VCAN_CACHE") or os.path.join(REPO, "build", "vcan")
    return cache._ready(root, os.path.join(root, "kernel.txt"))


# --- end to end: every job starts now, two at a time ----------------------------------

def vcan_run(args, stdin=b"", timeout=180, env=None):
    t0 = time.monotonic()
    r = subprocess.run([RUN] + args, input=stdin, capture_output=True, cwd=REPO,
                       env=env, timeout=timeout)
    r.elapsed = time.monotonic() - t0
    return r


def _io_job():
    os.makedirs(SCRATCH, exist_ok=True)
    rw_tmp = "/tmp/vcan-run-test.%d" % os.getpid()  # under the guest's tmpfs /tmp
    rw_build = os.path.join(SCRATCH, "rw.%d" % os.getpid())
    probe = os.path.join(SCRATCH, "ro-probe")  # not under --rw: read-only in the guest
    for d in (rw_tmp, rw_build, probe):
        shutil.rmtree(d, ignore_errors=True)
    blob = os.urandom(1 << 20)
    script = ('cat >"$1/stdin.bin"; echo out1; echo err1 >&2; printf "%s" "$WEIRD" >"$2/env.txt"; '
              'pwd >"$2/cwd.txt"; echo via-dev-stdout >/dev/stdout; echo via-dev-stderr >/dev/stderr; '
              'mkdir "$3" 2>/dev/null && ro=writable || ro=read-only; '
              '"$4" -c "import os; os.openpty()" && echo ok >"$1/pty.txt"; '
              'echo shm >/dev/shm/vcan-run-test.$$ && rm /dev/shm/vcan-run-test.$$ && echo ok >"$1/shm.txt"; '
              'echo "$PYTHONDONTWRITEBYTECODE $VCAN_RUN_MODE $ro" >"$1/flags.txt"; exit 0')
    env = dict(os.environ, WEIRD=WEIRD)
    r = vcan_run(["--rw", rw_tmp, "--rw", rw_build, "--timeout", "120", "--",
                  "sh", "-c", script, "sh", rw_tmp, rw_build, probe, PY], stdin=blob, env=env)
    files = {}
    for d in (rw_tmp, rw_build):
        for name in os.listdir(d) if os.path.isdir(d) else []:
            with open(os.path.join(d, name), "rb") as f:
                files[name] = f.read()
        shutil.rmtree(d, ignore_errors=True)
    shutil.rmtree(probe, ignore_errors=True)
    return r, files, blob


def _status_job():
    return vcan_run(["-q", "--bus", "can0", "--bus", "robots", "--timeout", "120", "--",
                     "sh", "-c", "ip -br link show type vcan; exit 7"])


def _pycan_job():
    return vcan_run(["-q", "--buses", "2", "--timeout", "150", "--",
                     PY, HERE + "/pycan_check.py", "vcan0", "vcan1"])


def _timeout_job():
    return vcan_run(["--timeout", "8", "--", "sleep", "600"])


def _concurrent_job():
    """Two runs at once, each round-tripping its own frame on vcan0 (candump_check.sh):
    neither may see the other's, and both clean up their run directories."""
    tmp = os.path.join(SCRATCH, "tmp.%d" % os.getpid())
    os.makedirs(tmp, exist_ok=True)
    procs = [subprocess.Popen([RUN, "-q", "--buses", "2", "--timeout", "150", "--",
                               "sh", HERE + "/candump_check.sh", frame],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO,
                              env=dict(os.environ, TMPDIR=tmp))
             for frame in ("111#01", "222#02")]
    results = [p.communicate(timeout=180) + (p.returncode,) for p in procs]
    left = os.listdir(tmp)
    if not left:
        os.rmdir(tmp)
    return results, left


def _native_in_guest_job():
    if NATIVE:
        return None
    inner = ("tools/vcan-run --native --buses 2 -- sh -c 'echo $VCAN_RUN_MODE; ip -br link show type vcan; "
             "exit 3'; echo rc=$?; tools/vcan-run --native --no-netns --bus extra -- true; "
             "echo rc=$?; ip -br link show type vcan")
    return vcan_run(["-q", "--timeout", "150", "--", "sh", "-c", inner])


def _slcan_job():
    """--slcan: python-can's slcan interface here, on the guest's vcan0 through slcand and
    can-gw. The guest sends 123#0102 until a frame 7A5 comes back (candump -n 1 ends)."""
    if NATIVE:
        return None
    import can  # the venv's: pyserial for socket:// URLs
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    script = ("candump -L -n 1 vcan0,7A5:7FF >/tmp/got & d=$!; "
              "while kill -0 $d 2>/dev/null; do cansend vcan0 123#0102; sleep 0.2; done; cat /tmp/got")
    proc = subprocess.Popen([RUN, "-q", "--slcan", str(port), "--timeout", "300", "--", "sh", "-c", script],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO)
    got, bus = None, None
    for _ in range(100):  # QEMU listens once it has started
        try:
            bus = can.Bus(interface="slcan", channel="socket://127.0.0.1:%d" % port, bitrate=500000,
                          sleep_after_open=0)
            break
        except can.CanError:
            time.sleep(0.2)
    try:
        deadline = time.monotonic() + 300
        while bus is not None and got is None and time.monotonic() < deadline and proc.poll() is None:
            m = bus.recv(0.5)
            if m is not None and m.arbitration_id == 0x123:
                got = m
                bus.send(can.Message(arbitration_id=0x7A5, data=b"\xca\xfe", is_extended_id=False))
    finally:
        if bus is not None:
            bus.shutdown()
        else:
            proc.kill()
    out, err = proc.communicate(timeout=300)
    return got, out, err, proc.returncode


_JOBS = (_pycan_job, _concurrent_job, _io_job, _native_in_guest_job, _status_job, _timeout_job, _slcan_job)
_started = {}


def job(name):
    """The result of one end-to-end job; the first call starts them all, two at a time."""
    if not _started:
        pool = concurrent.futures.ThreadPoolExecutor(max_workers=2)
        _started.update({f.__name__: pool.submit(f) for f in _JOBS})
    return _started[name].result(timeout=400)


def test_exit_status_zero_stdout_stderr_separated():
    r, _, _ = job("_io_job")
    assert r.returncode == 0, r.stderr
    assert r.stdout == b"out1\nvia-dev-stdout\n"  # nothing from the kernel or QEMU
    m = MODE_LINE.match(r.stderr.decode())
    assert m and m.group(1) == MODE, r.stderr
    assert r.stderr[m.end():] == b"err1\nvia-dev-stderr\n"


def test_stdin_cwd_env_rw_write_back_pty_and_shm():
    r, files, blob = job("_io_job")
    assert r.returncode == 0, r.stderr
    assert files["stdin.bin"] == blob
    assert files["cwd.txt"] == (REPO + "\n").encode()
    assert files["env.txt"].decode() == WEIRD
    assert files["pty.txt"] == files["shm.txt"] == b"ok\n"  # the SIL plant may use a pty
    if MODE == "vm":
        # The checkout is read-only in the guest, unless it lies under a guest tmpfs (a CI
        # clone in /tmp): then vcan-run exports it writable so the guest can see it at all.
        repo_hidden = any(REPO.startswith(t + "/") for t in ("/tmp", "/run", "/dev/shm"))
        assert files["flags.txt"] == (b"1 vm writable\n" if repo_hidden else b"1 vm read-only\n")
    else:
        assert files["flags.txt"].split()[-2:] == [b"native", b"writable"]


def test_nonzero_exit_status_and_named_buses():
    r = job("_status_job")
    assert r.returncode == 7, r.stderr
    assert r.stderr == b""  # -q: no mode line
    lines = r.stdout.decode().splitlines()
    assert [line.split()[0] for line in lines] == ["can0", "robots"]
    assert all("UP" in line.split()[2] for line in lines), lines


def test_concurrent_cansend_candump_round_trips_and_can_gw():
    results, left = job("_concurrent_job")
    for (out, err, rc), frame in zip(results, ("111#01", "222#02")):
        assert rc == 0, err
        lines = out.decode().splitlines()
        assert re.fullmatch(r"\(\d+\.\d+\) vcan0 " + frame, lines[0]), lines
        if MODE == "vm":  # the guest kernel has can-gw: a routed frame must arrive on vcan1
            assert re.fullmatch(r"\(\d+\.\d+\) vcan1 456#CAFE", lines[1]), lines
        assert len(lines) == 2
    assert left == []
    if MODE == "vm":
        assert "can-gw" in prepared_image().modules


def test_python_can_round_trip_periodic_and_separate_buses():
    r = job("_pycan_job")
    assert r.returncode == 0, r.stdout + r.stderr
    out = r.stdout.decode()
    for check in ("round trip vcan0 id 0x123", "round trip vcan0 id 0x1ABCDE0", "send_periodic",
                  "frame arrives on the other bus", "frame does not leak"):
        assert "ok " + check in out, out
    assert "FAIL" not in out


def test_slcan_adapter_carries_frames_both_ways():
    if NATIVE:
        pytest.skip("--slcan is a guest feature; natively the buses are opened directly")
    got, out, err, rc = job("_slcan_job")
    assert rc == 0, err
    assert got is not None and bytes(got.data) == b"\x01\x02" and not got.is_extended_id, got
    assert re.fullmatch(rb"\(\d+\.\d+\) vcan0 7A5#CAFE\n", out), out


def test_timeout_kills_and_says_so():
    r = job("_timeout_job")
    assert r.returncode == 124
    assert b"timeout" in r.stderr and r.stdout == b""
    assert r.elapsed < 30


def test_native_mode_inside_the_guest():
    r = job("_native_in_guest_job")
    if r is None:
        pytest.skip("this kernel has vcan: every other test here already runs natively")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.decode().splitlines()
    assert lines[0] == "native"
    assert [l.split()[0] for l in lines[1:3]] == ["vcan0", "vcan1"]
    assert lines[3:5] == ["rc=3", "rc=0"]
    assert [l.split()[0] for l in lines[5:]] == ["vcan0"]  # the guest's own bus; extra is gone
