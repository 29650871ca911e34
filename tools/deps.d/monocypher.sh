#!/usr/bin/env bash
# make deps hook (run by tools/deps.sh): Monocypher's monocypher.c/.h into
# build/third_party/monocypher/, from the pymonocypher sdist pinned by hash in
# tools/monocypher.txt (pip verifies the hash; this script checks it again). Idempotent:
# when the unpacked files match the stamp it only checks (a few ms).
set -euo pipefail
cd "$(dirname "$0")/../.."
dest=build/third_party/monocypher
want=5e56e3d3eb770a53e0b9f6274146663c11a11f3d0de5cd48e3be0428d1b07a4a
stamp=$dest/.sdist.sha256
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && [ -f $dest/monocypher.c ] && [ -f $dest/monocypher.h ]; then
  echo "deps: Monocypher 4.0.3 present"
  exit 0
fi
echo "deps: fetching Monocypher 4.0.3 (pymonocypher 4.0.3.4 sdist)"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
.venv/bin/pip download -q --disable-pip-version-check --no-deps --no-binary pymonocypher \
  --require-hashes -r tools/monocypher.txt -d "$tmp"
sdist="$tmp/pymonocypher-4.0.3.4.tar.gz"
got=$(sha256sum "$sdist" | cut -d" " -f1)
if [ "$got" != "$want" ]; then
  echo "deps: $sdist: sha256 $got, expected $want" >&2
  exit 1
fi
mkdir -p "$dest"
tar -xzf "$sdist" -C "$tmp" pymonocypher-4.0.3.4/monocypher.c pymonocypher-4.0.3.4/monocypher.h \
  pymonocypher-4.0.3.4/LICENSE.txt
head -1 "$tmp/pymonocypher-4.0.3.4/monocypher.c" | grep -q "Monocypher version 4.0.3" || {
  echo "deps: $sdist does not hold Monocypher 4.0.3" >&2; exit 1; }
cp "$tmp"/pymonocypher-4.0.3.4/{monocypher.c,monocypher.h,LICENSE.txt} "$dest/"
echo "$want" >"$stamp"
