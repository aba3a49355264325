"""Ahead-of-time compilation of a pure tensor function into an AOTInductor package.

:func:`package` exports the function (``torch.export``, the batch axis dynamic where asked) and
compiles it with AOTInductor (C++ through the system compiler: seconds to minutes of CPU) into a
``.pt2`` file. :mod:`vanet.kernels.cache` decides what to compile, stores the package and loads
it; this module only makes it. inductor is imported here, on the first compile only: a process
that loads kernels never imports it.
"""

from __future__ import annotations

import dataclasses
import resource
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

#: The inductor option that keeps a kernel's temporaries in C++ stack arrays (a static batch).
STACK_OPTION = "aot_inductor.allow_stack_allocation"


def package(
    function: Callable[..., Sequence[torch.Tensor]],
    example_inputs: Sequence[torch.Tensor],
    dynamic: Sequence[bool | int | None],
    options: Mapping[str, Any],
    path: Path,
) -> dict[str, float]:
    """Export and compile ``function`` into the package ``path``; what it cost.

    Args:
        function: ``(*tensors) -> sequence of tensors``, pure (nothing captured but constants).
        example_inputs: Inputs of the shapes, dtypes and device it will be called with.
        dynamic: Per input, its dynamic batch axis (>= 1 rows; the examples need at least two
            there): True the first, an int that axis (negative from the last), False or None
            none; empty: every shape static.
        options: inductor's options (``inductor_configs``); :data:`STACK_OPTION` selects the
            C++ wrapper that keeps temporaries on the stack.
        path: Where the package is written.

    Returns:
        ``wall_seconds`` and ``cpu_seconds`` (this process and the C++ compiler) of the compile.

    Raises:
        Whatever export or inductor raise (an unsupported operation, no C++ compiler).
    """
    from torch._inductor import aoti_compile_and_package  # deferred: inductor is slow to import

    class Wrapped(torch.nn.Module):
        def forward(self, *inputs):
            return tuple(function(*inputs))

    shapes = None
    if any(batch_axis(d) is not None for d in dynamic):
        rows = torch.export.Dim("batch", min=1)
        axes = []
        for d, t in zip(dynamic, example_inputs):
            axis = batch_axis(d)
            axes.append(None if axis is None else {axis % t.ndim: rows})
        shapes = (tuple(axes) + (None,) * (len(example_inputs) - len(axes)),)
    wall, cpu = time.perf_counter(), _cpu_seconds()
    _cpu_wrapper(bool(options.get(STACK_OPTION)))
    with torch.inference_mode(False):
        program = torch.export.export(Wrapped(), tuple(example_inputs), dynamic_shapes=shapes)
        aoti_compile_and_package(program, package_path=str(path), inductor_configs=dict(options))
    return {"wall_seconds": time.perf_counter() - wall, "cpu_seconds": _cpu_seconds() - cpu}


def batch_axis(batched: bool | int | None) -> int | None:
    """An input's batch axis from its ``batched`` entry: True the first, an int that one."""
    if batched is None or batched is False:
        return None
    return 0 if batched is True else int(batched)


def _cpu_wrapper(stack: bool) -> None:
    """Make inductor's C++ wrapper for the CPU the one this compile asks for (stack or heap).

    inductor picks that class once per process, from the first compile's
    :data:`STACK_OPTION` (its backend registration is cached): without this, a single-row kernel
    compiled after another kernel in the same process silently keeps its temporaries on the
    heap, and a dynamic kernel compiled after a single-row one gets the stack-allocating wrapper.
    """
    from torch._inductor.codegen import common
    from torch._inductor.codegen.cpp_wrapper_cpu import CppWrapperCpu
    from torch._inductor.codegen.cpp_wrapper_cpu_array_ref import CppWrapperCpuArrayRef

    common.init_backend_registration()
    cpu = common.device_codegens.get("cpu")
    wanted = CppWrapperCpuArrayRef if stack else CppWrapperCpu
    if cpu is not None and cpu.cpp_wrapper_codegen is not wanted:
        common.device_codegens["cpu"] = dataclasses.replace(cpu, cpp_wrapper_codegen=wanted)


def _cpu_seconds() -> float:
    """CPU time of this process and of its finished children (the C++ compiler) [s]."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime
