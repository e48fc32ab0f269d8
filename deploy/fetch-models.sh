#!/usr/bin/env bash
# Fetches what perception needs at run time, from package registries only:
#   - ONNX Runtime's shared library, from the PyPI `onnxruntime` wheel (ort loads it dynamically);
#   - with --upstream, YOLOX-Nano from its upstream release (MediaPipe's face models have no
#     ONNX release: convert them as docs/perception.md explains, or use a prepared model folder).
# Prints `export` lines for the environment; use:  eval "$(deploy/fetch-models.sh)"
set -euo pipefail

cache="${SOCRATES_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/socrates}"
ort_version="1.31.1"
ort_dir="$cache/onnxruntime-$ort_version"
lib="$ort_dir/libonnxruntime.so.$ort_version"

if [ ! -f "$lib" ]; then
  mkdir -p "$ort_dir"
  tmp="$(mktemp -d)"
  python3 -m pip download "onnxruntime==$ort_version" --no-deps --only-binary=:all: \
    --platform manylinux_2_28_x86_64 --python-version 3.11 -d "$tmp" --quiet >&2
  python3 - "$tmp" "$ort_dir" "$ort_version" <<'PY'
import glob, sys, zipfile
tmp, out, version = sys.argv[1:]
wheel = glob.glob(f"{tmp}/onnxruntime-*.whl")[0]
name = f"onnxruntime/capi/libonnxruntime.so.{version}"
with zipfile.ZipFile(wheel) as z, open(f"{out}/libonnxruntime.so.{version}", "wb") as f:
    f.write(z.read(name))
PY
  rm -rf "$tmp"
fi
echo "export ORT_DYLIB_PATH='$lib'"

if [ "${1:-}" = "--upstream" ]; then
  models="${SOCRATES_MODELS:-$cache/models}"
  mkdir -p "$models"
  if [ ! -f "$models/yolox_nano.onnx" ]; then
    curl -fsSL -o "$models/yolox_nano.onnx" \
      https://github.com/Megvii-BaseDetection/YOLOX/releases/download/0.1.1rc0/yolox_nano.onnx >&2
  fi
  echo "export SOCRATES_MODELS='$models'"
fi
