"""`NCSDF_GPU_TESTS_ON=cpu` runs the GPU tests on the CPU (a dry run of their own code) instead of skipping them."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]


def gpu_tests(selection: str, device: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "NCSDF_GPU_TESTS_ON"}
    if device is not None:
        env["NCSDF_GPU_TESTS_ON"] = device
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "gpu",
                           "tests/test_gpu.py", "-k", selection], cwd=ROOT, env=env, capture_output=True, text=True,
                          check=False)


def test_the_gpu_tests_run_on_the_cpu_when_asked():
    result = gpu_tests("up_sampling_cache or bf16_matches", "cpu")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "2 passed" in result.stdout and "skipped" not in result.stdout


@pytest.mark.skipif(torch.cuda.is_available(), reason="with CUDA the GPU tests run")
def test_without_cuda_or_the_switch_the_gpu_tests_are_skipped():
    result = gpu_tests("up_sampling_cache", None)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "1 skipped" in result.stdout and "passed" not in result.stdout
