#!/usr/bin/env bash
# Puts the ONNX Runtime C library that the server opens at start (ort `load-dynamic`) into .ort/.
# It comes from the pinned PyPI wheel, the only registry we can rely on (ort's own download
# fails behind firewalls). Idempotent; verifies the wheel's sha256.
set -euo pipefail
cd "$(dirname "$0")/.."
VERSION=1.31.1
SHA256=5752bd508126ae7c49894d3b9d2e83f0c3d487319246d04c444b393308d7ad7f
DEST=.ort
LIB="$DEST/libonnxruntime.so.$VERSION"
if [ -f "$LIB" ]; then echo "onnxruntime $VERSION already in $LIB"; exit 0; fi
mkdir -p "$DEST/wheel"
python3 -m pip download -q --no-deps --only-binary=:all: --platform manylinux_2_28_x86_64 \
  --python-version 3.11 --implementation cp "onnxruntime==$VERSION" -d "$DEST/wheel"
WHEEL=$(ls "$DEST"/wheel/onnxruntime-"$VERSION"-*.whl | head -n1)
echo "$SHA256  $WHEEL" | sha256sum -c - >/dev/null
python3 - "$WHEEL" "$LIB" <<'PY'
import sys, zipfile, shutil
wheel, out = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(wheel) as z:
    name = next(n for n in z.namelist() if n.endswith("capi/libonnxruntime.so." + out.rsplit(".so.", 1)[1]))
    with z.open(name) as src, open(out, "wb") as dst:
        shutil.copyfileobj(src, dst)
PY
ln -sf "libonnxruntime.so.$VERSION" "$DEST/libonnxruntime.so"
rm -rf "$DEST/wheel"
echo "onnxruntime $VERSION -> $LIB"
