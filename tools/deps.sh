#!/usr/bin/env bash
# make deps: install what the project needs on a fresh Debian bookworm machine.
# Idempotent: every step checks first and skips what is already there.
set -euo pipefail
cd "$(dirname "$0")/.."

# Debian packages, by what needs them.
pkgs=(
  build-essential pkg-config check          # C build and the Check unit-test framework
  coinor-libclp-dev coinor-libcbc-dev       # the LP and MIP solvers of the plan certificate
  clang libclang-rt-14-dev llvm             # libFuzzer and sanitizers
  gcc-arm-none-eabi libnewlib-arm-none-eabi # Cortex-M4F cross build
  binutils-arm-none-eabi
  can-utils iproute2                        # candump/cansend, ip link
  qemu-system-x86 qemu-system-arm           # virtual-CAN guest and processor-in-the-loop
  busybox-static cpio kmod                  # the guest's initramfs
  valgrind
  libsodium-dev                             # the host programs' MAC (keyed BLAKE2b)
  chromium                                  # tsc-web browser tests (driven by Playwright)
  python3-venv
)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# python3-venv is only needed when the python3 on PATH is Debian's own.
if [[ " ${missing[*]} " == *" python3-venv "* ]] && python3 -c 'import venv, ensurepip' 2>/dev/null; then
  missing=("${missing[@]/python3-venv}")
fi
read -r -a missing <<<"${missing[*]}"
if ((${#missing[@]})); then
  echo "deps: installing Debian packages: ${missing[*]}"
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -q
  $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
else
  echo "deps: Debian packages present"
fi

# Python virtualenv at .venv, reinstalled only when requirements change.
venv=.venv
stamp=$venv/.requirements.sha256
want=$( (cat tools/requirements.txt; cat tools/pyproject.toml 2>/dev/null || true) | sha256sum | cut -d" " -f1)
if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  echo "deps: $venv up to date"
else
  echo "deps: setting up $venv"
  [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check -r tools/requirements.txt
  if [ -f tools/pyproject.toml ]; then
    "$venv/bin/pip" install -q --disable-pip-version-check --no-deps -e tools
  fi
  echo "$want" >"$stamp"
fi

# Anything else a fragment needs prepared (e.g. the virtual-CAN guest's kernel) hooks in here.
for hook in tools/deps.d/*.sh; do
  [ -e "$hook" ] || continue
  bash "$hook"
done
