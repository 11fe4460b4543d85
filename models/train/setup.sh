#!/usr/bin/env bash
# Creates the training environment: a virtual environment in .venv-train/ at the repository root
# (git-ignored), from the pinned models/train/requirements.txt. Safe to rerun.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
venv="$root/.venv-train"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet --upgrade pip
"$venv/bin/pip" install --quiet -r "$root/models/train/requirements.txt"
"$venv/bin/python" -c "import torch, onnx, onnxruntime; print('torch', torch.__version__, 'onnx', onnx.__version__, 'ort', onnxruntime.__version__)"
