"""Which number format the networks compute in: the one rule every module shares."""

from __future__ import annotations

import functools

PRECISIONS = ("auto", "bf16", "fp32")


@functools.cache
def cpu_has_bf16() -> bool:
    """Whether this CPU multiplies bfloat16 natively (AMX-BF16 or AVX-512 BF16)."""
    try:
        with open("/proc/cpuinfo") as f:
            flags = f.read()
    except OSError:
        return False
    return "amx_bf16" in flags or "avx512_bf16" in flags


def resolve_precision(precision: str, device: str = "cpu") -> str:
    """'auto' -> 'bf16' on a CPU with native bfloat16 (4-10x faster matmuls at the project's
    sizes), else 'fp32'; 'bf16' and 'fp32' stay. Anything else is an error."""
    if precision not in PRECISIONS:
        raise ValueError(f"unknown precision {precision!r}; known: {', '.join(PRECISIONS)}")
    if precision == "auto":
        return "bf16" if str(device).startswith("cpu") and cpu_has_bf16() else "fp32"
    return precision
