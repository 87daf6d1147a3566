"""Where and how the learner computes: the device, the arithmetic precision (bf16 where it is
fast), and the one worker thread that runs the world model's backward beside behavior learning."""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import torch

ISA_WITHOUT_BF16 = {
    "ONEDNN_MAX_CPU_ISA": {
        "SSE41", "AVX", "AVX2", "AVX2_VNNI", "AVX2_VNNI_2", "AVX512_CORE", "AVX512_CORE_VNNI",
    },
    "ATEN_CPU_CAPABILITY": {"default", "avx2"},
}  # fmt: skip
"""ISA caps (oneDNN's and ATen's environment variables) that rule out the bf16 kernels: with
one set, a CPU runs as one without AVX512-BF16/AMX would (the test suite's portable pass)."""


def bf16_fast_on_cpu() -> bool:
    """Whether bfloat16 matmuls are fast here: the CPU has AVX512-BF16 or AMX, and no ISA cap
    in the environment (`ISA_WITHOUT_BF16`) keeps torch from using them."""
    for var, capped in ISA_WITHOUT_BF16.items():
        if os.environ.get(var, "").strip() in capped | {v.upper() for v in capped}:
            return False
    cpu = torch.cpu
    return bool(
        getattr(cpu, "_is_avx512_bf16_supported", lambda: False)()
        or getattr(cpu, "_is_amx_tile_supported", lambda: False)()
    )


def resolve_precision(precision: str, device: torch.device) -> str:
    """The learner's arithmetic for `precision` on `device`: `auto` is bf16 where bfloat16 is
    fast (a CPU with AVX512-BF16 or AMX, `bf16_fast_on_cpu`, a CUDA GPU that supports bf16),
    fp32 elsewhere."""
    if precision != "auto":
        return precision
    if device.type == "cuda":
        return "bf16" if torch.cuda.is_bf16_supported() else "fp32"
    return "bf16" if bf16_fast_on_cpu() else "fp32"


_BACKWARD_THREAD: ThreadPoolExecutor | None = None


def _backward_thread() -> ThreadPoolExecutor:
    """The one worker thread that runs world-model backwards for `Agent.update` (`overlap`)."""
    global _BACKWARD_THREAD
    if _BACKWARD_THREAD is None:
        _BACKWARD_THREAD = ThreadPoolExecutor(1, thread_name_prefix="dreamer-backward")
    return _BACKWARD_THREAD


def resolve_device(name: str) -> str:
    """`auto` -> cuda when available, else cpu."""
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device 'cuda' requested but torch.cuda.is_available() is False")
    return name


def on_backward_thread(fn: Callable[[], Any]) -> Future:
    """Run `fn` on the backward thread with the calling thread's intra-op thread count.

    OpenMP's and MKL's thread counts are per-thread settings (`omp_set_num_threads`,
    `mkl_set_num_threads_local`); torch applies its own count to a new thread only at the
    thread's first ATen parallel op, so a fresh worker runs the kernels before it (170 of the
    426 backward nodes of the lidar agent, its first matmuls among them) with the hardware
    default instead. MKL's sgemm splits its reduction by thread count on some CPUs (an Intel
    Xeon with AVX-512, not AMX), so there the overlapped backward gave other bits than the
    sequential one (issue 28). Setting the count first makes the worker run every kernel as
    the caller would, on every CPU.
    """
    threads = torch.get_num_threads()

    def job() -> Any:
        torch.set_num_threads(threads)
        return fn()

    return _backward_thread().submit(job)
