"""The machine a benchmark ran on, printed beside every timing.

Examples:
    >>> isinstance(cpu_model(), str)
    True
"""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path

import torch
import torchrl


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def milliseconds(fn, repeats: int) -> float:
    """Milliseconds per call of ``fn`` over ``repeats`` calls, after one untimed call."""
    fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return 1e3 * (time.perf_counter() - start) / repeats


def synchronize(device: torch.device | str) -> None:
    """Wait for ``device``'s queued kernels (a GPU runs them asynchronously); nothing on CPU."""
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize(device)


def machine_line(device: torch.device | str = "cpu") -> str:
    """One line naming the CPU, its cores, torch's threads, the load and the versions (and
    the GPU, for a cuda ``device``)."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    gpu = ""
    if torch.device(device).type == "cuda":
        gpu = f"GPU: {torch.cuda.get_device_name(device)}; "
    return gpu + (
        f"CPU: {cpu_model()}, {os.cpu_count()} cores, torch threads {torch.get_num_threads()}, "
        f"load average {load:.1f} (a busy machine skews the rows); torch {torch.__version__}, "
        f"torchrl {torchrl.__version__}, Python {platform.python_version()}"
    )
