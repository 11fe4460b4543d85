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
# PyPI's torch 2.5.1 for Linux x86-64 is the CUDA 12.4 build (it runs on a CPU, with ~3 GB of
# nvidia-* wheels beside it). Where PyTorch's own index can be reached, TORCH_INDEX picks the
# CPU-only build instead: TORCH_INDEX=https://download.pytorch.org/whl/cpu models/train/setup.sh
if [ -n "${TORCH_INDEX:-}" ]; then
    "$venv/bin/pip" install --quiet --index-url "$TORCH_INDEX" torch==2.5.1
fi
"$venv/bin/pip" install --quiet -r "$root/models/train/requirements.txt"
"$venv/bin/python" -c "import torch, onnx, onnxruntime, scipy; print('torch', torch.__version__, 'onnx', onnx.__version__, 'ort', onnxruntime.__version__, 'scipy', scipy.__version__)"
