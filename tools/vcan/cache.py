"""The guest's kernel and initramfs, prepared once and cached under build/vcan/.

Debian's stock kernel (the package linux-image-amd64 depends on) is fetched with
`apt-get download` and unpacked with `dpkg -x` (nothing is installed); only the kernel
image and the modules the guest loads are kept. The initramfs is a newc cpio archive
written here directly: busybox-static, the module files in dependency order and init.sh.

Layout:
  build/vcan/kernel.txt              the pinned kernel package (first line)
  build/vcan/<abi>/package           the package and the .deb it came from (its version)
  build/vcan/<abi>/vmlinux           the uncompressed kernel; <abi> e.g. 6.1.0-58-amd64
  build/vcan/<abi>/modules/*.ko      the kept modules
  build/vcan/<abi>/initramfs.cpio    rebuilt when its inputs change (see initramfs.key)
"""

from __future__ import annotations

import fcntl
import hashlib
import lzma
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from typing import BinaryIO

HERE = os.path.dirname(os.path.abspath(__file__))
INIT_SH = os.path.join(HERE, "init.sh")
BUSYBOX = "/bin/busybox"
META_PACKAGE = "linux-image-amd64"

# Loaded in dependency order (closed over `depends=` below, so a kernel that splits a
# module differently still loads). OPTIONAL ones are kept when the kernel has them.
REQUIRED_MODULES = [
    "virtio_ring",
    "virtio",
    "virtio_pci_modern_dev",
    "virtio_pci_legacy_dev",
    "virtio_pci",
    "9pnet",
    "9pnet_virtio",
    "netfs",
    "fscache",
    "9p",
    "virtio_console",
    "can",
    "can-dev",
    "can-raw",
    "vcan",
    "can-bcm",
    "slcan",
]
OPTIONAL_MODULES = ["can-gw"]


class CacheError(Exception):
    """The guest cannot be prepared; the text says what failed."""


class Image:
    """A prepared guest: kernel path, initramfs path, kernel ABI, module names."""

    def __init__(self, root: str, abi: str, modules: list[str]) -> None:
        self.dir = os.path.join(root, abi)
        self.abi = abi
        self.kernel = os.path.join(self.dir, "vmlinux")
        self.initrd = os.path.join(self.dir, "initramfs.cpio")
        self.modules = modules

    def describe(self) -> str:
        """e.g. 'linux-image-6.1.0-58-amd64 6.1.194-1 (can-gw: yes)'."""
        deb = (_read(os.path.join(self.dir, "package")) or "?").split()[-1]
        version = deb.split("_")[1] if deb.count("_") == 2 else "?"
        return "linux-image-%s %s (can-gw: %s)" % (self.abi, version, "yes" if "can-gw" in self.modules else "no")


def _log(quiet: bool, msg: str) -> None:
    if not quiet:
        print("vcan-run: " + msg, flush=True, file=sys.stderr)


def resolve_kernel_package() -> tuple[str, str]:
    """(linux-image-<abi> package, abi) the meta package depends on, via apt-cache."""
    try:
        out = subprocess.run(["apt-cache", "depends", META_PACKAGE], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as e:
        raise CacheError("apt-cache depends %s failed: %s" % (META_PACKAGE, e)) from e
    m = re.search(r"Depends:\s*(linux-image-(\d[^\s]*-amd64))\s*$", out, re.M)
    if not m:
        raise CacheError(
            "cannot find the kernel %s depends on (apt lists missing? try apt-get update) in:\n%s" % (META_PACKAGE, out)
        )
    return m.group(1), m.group(2)


def has_pvh_entry(elf: bytes) -> bool:
    """True for a 64-bit ELF with a Xen note XEN_ELFNOTE_PHYS32_ENTRY (18) in a PT_NOTE."""
    if elf[:5] != b"\x7fELF\x02":
        return False
    (phoff,) = struct.unpack_from("<Q", elf, 0x20)
    phentsize, phnum = struct.unpack_from("<HH", elf, 0x36)
    for i in range(phnum):
        p_type, _, p_offset, _, _, p_filesz = struct.unpack_from("<IIQQQQ", elf, phoff + i * phentsize)
        pos, end = p_offset, p_offset + p_filesz
        while p_type == 4 and pos + 12 <= end:
            namesz, descsz, ntype = struct.unpack_from("<III", elf, pos)
            name = elf[pos + 12 : pos + 12 + namesz]
            if name == b"Xen\x00" and ntype == 18:
                return True
            pos += 12 + (namesz + 3) // 4 * 4 + (descsz + 3) // 4 * 4
    return False


def extract_vmlinux(vmlinuz: str, vmlinux: str) -> None:
    """Decompress the ELF kernel inside an xz-compressed bzImage. QEMU boots it directly
    (PVH entry, CONFIG_PVH=y in Debian's kernel), which skips the guest-side
    decompression: about 2.8 s of a TCG boot."""
    with open(vmlinuz, "rb") as f:
        data = f.read()
    start = data.find(b"\xfd7zXZ\x00")
    if start < 0:
        raise CacheError("%s is not xz-compressed; cannot extract vmlinux" % vmlinuz)
    try:
        elf = lzma.LZMADecompressor(format=lzma.FORMAT_XZ).decompress(data[start:])
    except lzma.LZMAError as e:
        raise CacheError("cannot decompress %s: %s" % (vmlinuz, e)) from e
    if not has_pvh_entry(elf):
        raise CacheError("%s holds no ELF kernel with a PVH entry note" % vmlinuz)
    tmp = vmlinux + ".tmp.%d" % os.getpid()
    with open(tmp, "wb") as f:
        f.write(elf)
    os.replace(tmp, vmlinux)


def _modinfo_depends(path: str) -> list[str]:
    """The `depends=` field of a .ko file's .modinfo strings (no tool needed)."""
    with open(path, "rb") as f:
        data = f.read()
    m = re.search(rb"(?:^|\x00)depends=([^\x00]*)\x00", data)
    if not m or not m.group(1):
        return []
    return m.group(1).decode().split(",")


def _module_index(moddir: str) -> dict[str, str]:
    """Map module name (dashes and underscores both) -> .ko path under moddir."""
    index = {}
    for dirpath, _, files in os.walk(moddir):
        for name in files:
            if name.endswith(".ko"):
                base = name[:-3]
                index[base] = os.path.join(dirpath, name)
                index.setdefault(base.replace("-", "_"), os.path.join(dirpath, name))
    return index


def order_modules(index: dict[str, str], wanted: Sequence[str], optional: Sequence[str]) -> list[str]:
    """Names in load order: each module after its dependencies. Missing optional ones are
    dropped; a missing required one (or dependency) raises CacheError."""
    order: list[str] = []
    seen: set[str] = set()

    def visit(name: str, chain: list[str]) -> None:
        key = name if name in index else name.replace("-", "_")
        if key not in index:
            raise CacheError("module %s not in the kernel package" % name)
        ko = os.path.basename(index[key])[:-3]
        if ko in seen:
            return
        if ko in chain:
            raise CacheError("module dependency cycle: %s" % " -> ".join(chain + [ko]))
        for dep in _modinfo_depends(index[key]):
            visit(dep, chain + [ko])
        seen.add(ko)
        order.append(ko)

    for name in wanted:
        visit(name, [])
    for name in optional:
        if name in index or name.replace("-", "_") in index:
            visit(name, [])
    return order


class _Cpio:
    """Writes newc entries (owner root, mtime 0) to a binary file."""

    def __init__(self, out: BinaryIO) -> None:
        self.out = out
        self.ino = 0

    def add(self, name: str, mode: int, data: bytes = b"", rdev: tuple[int, int] = (0, 0)) -> None:
        """One entry: `mode` holds the file type bits; rdev (major, minor) for a device."""
        self.ino += 1
        name_b = name.encode() + b"\x00"
        fields = [self.ino, mode, 0, 0, 1, 0, len(data), 0, 0, rdev[0], rdev[1], len(name_b), 0]
        self.out.write(b"070701" + b"".join(b"%08X" % v for v in fields))
        self.out.write(name_b + b"\x00" * ((-(110 + len(name_b))) % 4))
        self.out.write(data + b"\x00" * ((-len(data)) % 4))


def write_initramfs(
    path: str, modules_dir: str, modules: Sequence[str], init_text: str, busybox: str = BUSYBOX
) -> None:
    """A newc cpio: dirs, /dev/console, busybox, init, modules and their load order."""
    dirs = ["bin", "dev", "proc", "sys", "run", "ctl", "root", "lib", "lib/modules"]
    with open(busybox, "rb") as f:
        bb = f.read()
    tmp = path + ".tmp.%d" % os.getpid()
    with open(tmp, "wb") as out:
        cpio = _Cpio(out)
        for d in dirs:
            cpio.add(d, 0o040755)
        cpio.add("dev/console", 0o020600, rdev=(5, 1))
        cpio.add("bin/busybox", 0o100755, bb)
        cpio.add("init", 0o100755, init_text.encode())
        for m in modules:
            with open(os.path.join(modules_dir, m + ".ko"), "rb") as f:
                cpio.add("lib/modules/%s.ko" % m, 0o100644, f.read())
        cpio.add("lib/modules/order", 0o100644, ("\n".join(modules) + "\n").encode())
        cpio.add("TRAILER!!!", 0)
        out.write(b"\x00" * ((-out.tell()) % 512))
    os.replace(tmp, path)


def _initramfs_key(modules: Sequence[str]) -> str:
    st = os.stat(BUSYBOX)
    with open(INIT_SH, "rb") as f:
        init = f.read()
    with open(__file__, "rb") as f:
        me = f.read()
    h = hashlib.sha256()
    for part in (init, me, ("%d:%d" % (st.st_size, st.st_mtime_ns)).encode(), " ".join(modules).encode()):
        h.update(hashlib.sha256(part).digest())
    return h.hexdigest()


def _read(path: str) -> str | None:
    try:
        with open(path) as f:
            return f.read().strip()
    except OSError:
        return None


def _write(path: str, text: str) -> None:
    tmp = path + ".tmp.%d" % os.getpid()
    with open(tmp, "w") as f:
        f.write(text + "\n")
    os.replace(tmp, path)


def _fetch_kernel(root: str, package: str, kdir: str, quiet: bool) -> str:
    """apt-get download + dpkg -x into a scratch dir; keep vmlinux and the modules."""
    deb_override = os.environ.get("VCAN_KERNEL_DEB")
    scratch = tempfile.mkdtemp(prefix=".fetch.", dir=root)
    try:
        if deb_override:
            deb = deb_override
        else:
            _log(quiet, "downloading %s (apt-get download, about 70 MB)" % package)
            cmd = ["apt-get", "download", "-q"]
            if os.geteuid() == 0:  # root: apt's _apt sandbox user cannot write scratch
                cmd += ["-o", "APT::Sandbox::User=root"]
            r = subprocess.run(cmd + [package], cwd=scratch, capture_output=True, text=True)
            debs = [f for f in os.listdir(scratch) if f.endswith(".deb")]
            if r.returncode != 0 or len(debs) != 1:
                raise CacheError(
                    "apt-get download %s failed (if the pinned version has left the "
                    "archive: tools/vcan-run --prepare --refresh):\n%s%s" % (package, r.stdout, r.stderr)
                )
            deb = os.path.join(scratch, debs[0])
        _log(quiet, "unpacking %s (dpkg -x)" % os.path.basename(deb))
        tree = os.path.join(scratch, "x")
        r = subprocess.run(["dpkg", "-x", deb, tree], capture_output=True, text=True)
        if r.returncode != 0:
            raise CacheError("dpkg -x %s failed:\n%s" % (deb, r.stderr))
        vmlinuz = [f for f in os.listdir(os.path.join(tree, "boot")) if f.startswith("vmlinuz-")]
        if len(vmlinuz) != 1:
            raise CacheError("no single vmlinuz in %s" % deb)
        abi = vmlinuz[0][len("vmlinuz-") :]
        index = _module_index(os.path.join(tree, "lib", "modules", abi))
        modules = order_modules(index, REQUIRED_MODULES, OPTIONAL_MODULES)
        stage = os.path.join(scratch, "stage")
        os.makedirs(os.path.join(stage, "modules"))
        extract_vmlinux(os.path.join(tree, "boot", vmlinuz[0]), os.path.join(stage, "vmlinux"))
        for m in modules:
            src = index[m] if m in index else index[m.replace("-", "_")]
            shutil.copy(src, os.path.join(stage, "modules", m + ".ko"))
        _write(os.path.join(stage, "modules.order"), "\n".join(modules))
        _write(os.path.join(stage, "package"), "%s %s" % (package, os.path.basename(deb)))
        if os.path.isdir(kdir):
            shutil.rmtree(kdir)
        os.rename(stage, kdir)
        return abi
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def ensure(root: str, quiet: bool = False, refresh: bool = False) -> Image:
    """Return a ready Image, fetching/building what is missing. Safe to call from
    concurrent runs (an exclusive lock serialises the preparation)."""
    os.makedirs(root, exist_ok=True)
    pin = os.path.join(root, "kernel.txt")
    image = _ready(root, pin)
    if image and not refresh:
        return image
    with open(os.path.join(root, ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        image = _ready(root, pin)
        if image and not refresh:
            return image
        pinned = _read(pin)
        if refresh or not pinned:
            package, abi = resolve_kernel_package()
            _write(
                pin,
                "%s\n# the kernel %s depends on, pinned by tools/vcan/cache.py; "
                "delete this file (or run tools/vcan-run --prepare --refresh) to re-resolve" % (package, META_PACKAGE),
            )
        else:
            package = pinned.splitlines()[0].strip()
            abi = package[len("linux-image-") :]
        kdir = os.path.join(root, abi)
        if not os.path.isfile(os.path.join(kdir, "vmlinux")) or not _has_required(
            _read(os.path.join(kdir, "modules.order"))
        ):
            got = _fetch_kernel(root, package, kdir, quiet)
            if got != abi:
                raise CacheError("%s unpacked kernel %s, expected %s" % (package, got, abi))
        order = _read(os.path.join(kdir, "modules.order"))
        if order is None:
            raise CacheError("%s: no modules.order" % kdir)
        modules = order.split()
        key = _initramfs_key(modules)
        image = Image(root, abi, modules)
        if _read(os.path.join(kdir, "initramfs.key")) != key or not os.path.isfile(image.initrd):
            _log(quiet, "building initramfs for %s" % abi)
            with open(INIT_SH) as f:
                init_text = f.read()
            write_initramfs(image.initrd, os.path.join(kdir, "modules"), modules, init_text)
            _write(os.path.join(kdir, "initramfs.key"), key)
        return image


def _has_required(order: str | None) -> bool:
    """A cached module list holds every REQUIRED_MODULES entry (a cache made before one
    was added is fetched again)."""
    have = set((order or "").replace("-", "_").split())
    return bool(have) and all(m.replace("-", "_") in have for m in REQUIRED_MODULES)


def _ready(root: str, pin: str) -> Image | None:
    """The cached Image if everything is present and current, else None (cheap: stats,
    two small reads and a hash of init.sh)."""
    pinned = _read(pin)
    if not pinned:
        return None
    abi = pinned.splitlines()[0].strip()[len("linux-image-") :]
    kdir = os.path.join(root, abi)
    order = _read(os.path.join(kdir, "modules.order"))
    if order is None or not _has_required(order) or not os.path.isfile(os.path.join(kdir, "vmlinux")):
        return None
    image = Image(root, abi, order.split())
    if not os.path.isfile(image.initrd):
        return None
    if _read(os.path.join(kdir, "initramfs.key")) != _initramfs_key(image.modules):
        return None
    return image
