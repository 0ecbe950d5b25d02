"""Kernels compiled by torch.compile on first use, with one clear error where the compiler is missing.

The fused Softplus (ncsdf/kernels/softplus.py) runs a few pure functions as compiled kernels
(one fused loop each) inside autograd Functions that hold their derivatives. A `KernelSet` holds such
functions, eager or compiled; eager runs the same formulas, the reference in the kernels' tests.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import torch


def compile_kernel(fn: Callable, name: str, switch: str, fallback: str, options: dict | None = None) -> Callable:
    """fn compiled by torch.compile (dynamic shapes, inductor `options`); a failure to build it is one error that
    names the kernel, the `switch` that asked for it and the `fallback` setting."""
    compiled = torch.compile(fn, dynamic=True, options=options or {})

    def call(*args):
        try:
            return compiled(*args)
        except Exception as error:  # the compiler's own errors are long; say what failed and what to do
            first_line = str(error).splitlines()[0] if str(error) else ""
            raise RuntimeError(
                f"{switch}: torch.compile could not build its {name!r} kernel ({type(error).__name__}: {first_line}). "
                f"It needs a C++ compiler on CPU or Triton on CUDA; use {fallback}."
            ) from error

    return call


class KernelSet:
    """Named kernels, eager or compiled once per process (compilation is lazy: on a kernel's first call)."""

    def __init__(self, kernels: Mapping[str, Callable], compiled: bool, switch: str, fallback: str,
                 options: Mapping[str, dict] | None = None) -> None:
        self.compiled = compiled
        self._sources = dict(kernels)
        self._switch, self._fallback = switch, fallback
        self._options = dict(options or {})
        self._fns: dict[str, Callable] = {}

    def __getitem__(self, name: str) -> Callable:
        fn = self._fns.get(name)
        if fn is None:
            fn = self._sources[name]
            if self.compiled:
                fn = compile_kernel(fn, name, self._switch, self._fallback, self._options.get(name))
            self._fns[name] = fn
        return fn
