"""The one place that picks the Mitsuba variant.

``$RADARSIM_JIT_DEBUG=1`` turns on Dr.Jit's debug mode (``JitFlag.Debug``: every gather and scatter
is bounds-checked and an out-of-bounds access is reported on stderr instead of read or written), in
this process and in the workers it starts; the test suite runs with it.

``$RADARSIM_LLVM_TARGET=CPU:WIDTH[:FEATURES]`` compiles Dr.Jit's CPU kernels for another x86-64
target than this CPU (Dr.Jit's ``jit_llvm_set_target``), e.g. ``haswell:8:-avx512f`` on an AVX-512
machine runs the kernels an AVX2-only CPU runs (``llvm_target()`` reads the target back). It must
name a target this CPU can execute.

Order: ``$RADARSIM_VARIANT`` if set; else the variant already set by the caller; else
``cuda_ad_mono`` when a CUDA GPU works; else ``llvm_ad_mono``. Dr.Jit's LLVM backend needs LLVM ≥ 16
on mesh scenes (LLVM 15 aborts with ``Cannot select ... fminimum``): when ``DRJIT_LIBLLVM_PATH``
is unset and Debian's ``libllvm19`` is installed, it is used.
"""

from __future__ import annotations

import ctypes
import functools
import os
from pathlib import Path

import numpy as np

_LLVM_CANDIDATES = ("/usr/lib/x86_64-linux-gnu/libLLVM-19.so", "/usr/lib/aarch64-linux-gnu/libLLVM-19.so",
                    "/usr/lib/llvm-19/lib/libLLVM-19.so", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
_INSTALL_HINT = ("install Mitsuba 3 and an LLVM ≥ 16 for its CPU backend: `pip install mitsuba drjit` and "
                 "`apt-get install libllvm19` (scripts/setup.sh does both), or use a machine with a CUDA GPU")


#: the JIT variants the wavefront tracer runs on, in the order ``mitsuba()`` tries them (scalar
#: variants trace one ray at a time and cannot hold its Dr.Jit wavefronts)
TRACER_VARIANTS = ("cuda_ad_mono", "llvm_ad_mono")


class BackendError(RuntimeError):
    """No Mitsuba variant could be loaded; the message says what to install."""


def _point_drjit_at_llvm19() -> None:
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return
    for candidate in _LLVM_CANDIDATES:
        if Path(candidate).exists():
            os.environ["DRJIT_LIBLLVM_PATH"] = candidate
            return


#: the environment variable that turns on Dr.Jit's bounds checks (``JitFlag.Debug``)
JIT_DEBUG_ENV = "RADARSIM_JIT_DEBUG"


#: the environment variable that picks the x86-64 target of Dr.Jit's CPU kernels
LLVM_TARGET_ENV = "RADARSIM_LLVM_TARGET"


@functools.cache
def _apply_jit_debug() -> None:
    """Dr.Jit's debug mode and CPU target when ``$RADARSIM_JIT_DEBUG`` / ``$RADARSIM_LLVM_TARGET``
    ask for them (Dr.Jit must be importable); once per process (``mitsuba()`` runs every frame)."""
    if os.environ.get(JIT_DEBUG_ENV, "") not in ("", "0"):
        import drjit as dr

        dr.set_flag(dr.JitFlag.Debug, True)
    target = os.environ.get(LLVM_TARGET_ENV, "")
    if target and llvm_target()[0] != target.split(":")[0]:
        cpu, width, *features = target.split(":", 2)
        if not width.isdigit() or int(width) not in (1, 4, 8, 16):
            raise BackendError(f"{LLVM_TARGET_ENV}={target}: expected CPU:WIDTH[:FEATURES] with WIDTH 1, 4, 8 or 16 "
                               f"lanes, e.g. haswell:8 for an AVX2 CPU")
        setter = _drjit_core()._Z19jit_llvm_set_targetPKcS0_j
        setter.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_uint32]
        setter(cpu.encode(), (features[0] if features else "").encode(), int(width))


def _drjit_core():
    """Dr.Jit's core library (``libdrjit-core``), for the functions its Python module does not expose."""
    import drjit as dr

    return ctypes.CDLL(str(Path(dr.__file__).parent / "libdrjit-core.so"))


def llvm_target() -> tuple[str, int, str]:
    """The CPU, vector width [lanes] and features Dr.Jit's LLVM backend compiles kernels for."""
    import drjit as dr
    import drjit.llvm  # noqa: F401 - initialises the LLVM backend

    dr.eval(drjit.llvm.Float(0.0))
    core = _drjit_core()
    cpu, width, features = (core._Z19jit_llvm_target_cpuv, core._Z21jit_llvm_vector_widthv,
                            core._Z24jit_llvm_target_featuresv)
    cpu.restype, width.restype, features.restype = ctypes.c_char_p, ctypes.c_uint32, ctypes.c_char_p
    return (cpu() or b"").decode(), int(width()), (features() or b"").decode()


def mitsuba():
    """Import Mitsuba with a variant set (see the module docstring) and return the module."""
    _point_drjit_at_llvm19()
    try:
        import mitsuba as mi
    except ImportError as exc:
        raise BackendError(f"Mitsuba 3 is not importable ({exc}); {_INSTALL_HINT}") from exc
    _apply_jit_debug()
    wanted = os.environ.get("RADARSIM_VARIANT")
    if wanted:
        try:
            mi.set_variant(wanted)
        except (ImportError, AttributeError, RuntimeError) as exc:
            raise BackendError(f"RADARSIM_VARIANT={wanted} does not load ({exc}); {_INSTALL_HINT}") from exc
        return mi
    if mi.variant() is not None:
        return mi
    errors = []
    for variant in TRACER_VARIANTS:
        if variant not in mi.variants():
            continue
        try:
            mi.set_variant(variant)
            import drjit as dr

            dr.eval(mi.Float(1.0) + 1.0)  # the backend really runs
            return mi
        except Exception as exc:  # noqa: BLE001 - any failure means try the next backend
            errors.append(f"{variant}: {exc}")
    raise BackendError(f"no Mitsuba variant works ({'; '.join(errors) or 'none compiled in'}); {_INSTALL_HINT}")


def variant_unavailable(variant: str) -> str | None:
    """Why ``variant`` cannot run here (not compiled into Mitsuba, no CUDA device or no LLVM), or
    None when it can; sets no variant."""
    _point_drjit_at_llvm19()
    try:
        import drjit as dr
        import mitsuba as mi
    except ImportError as exc:
        return f"Mitsuba 3 is not importable ({exc})"
    if variant not in mi.variants():
        return f"{variant} is not compiled into this Mitsuba build"
    if variant.startswith("cuda") and not dr.has_backend(dr.JitBackend.CUDA):
        return f"{variant} needs a CUDA GPU and driver (none found)"
    if variant.startswith("llvm") and not dr.has_backend(dr.JitBackend.LLVM):
        return f"{variant} needs LLVM for Dr.Jit's CPU backend (libLLVM not found)"
    return None


def drjit_llvm():
    """Dr.Jit's CPU array namespace (``drjit.llvm``), for NumPy-side kernels such as the FMCW
    synthesis's phases, whatever the Mitsuba variant."""
    _point_drjit_at_llvm19()
    try:
        import drjit.llvm as llvm
    except ImportError as exc:
        raise BackendError(f"Dr.Jit's LLVM backend is not importable ({exc}); {_INSTALL_HINT}") from exc
    _apply_jit_debug()
    return llvm


#: byte alignment of the buffers ``aligned_arrays`` hands to Dr.Jit (its widest vector loads)
_DRJIT_ALIGNMENT = 128


def aligned_arrays(array_type, *columns: np.ndarray) -> list:
    """Dr.Jit arrays (``array_type``, e.g. ``drjit.llvm.Float64``) of equally long 1-D NumPy
    ``columns``, from one buffer whose rows start on ``_DRJIT_ALIGNMENT`` bytes. Dr.Jit maps a
    NumPy array without copying and compiles its loads for that array's alignment: arrays from
    NumPy's allocator, aligned one frame and not the next, make a new kernel each time (2^k
    variants for k inputs); aligned rows make one."""
    dtype = np.dtype(np.float64 if "64" in array_type.__name__ else np.float32)
    n = len(columns[0]) if columns else 0
    per_row = _DRJIT_ALIGNMENT // dtype.itemsize
    stride = max(per_row, -(-n // per_row) * per_row)
    raw = np.empty(len(columns) * stride + per_row, dtype=dtype)
    offset = (-raw.ctypes.data % _DRJIT_ALIGNMENT) // dtype.itemsize
    rows = raw[offset: offset + len(columns) * stride].reshape(len(columns), stride)
    out = []
    for row, column in zip(rows, columns, strict=True):
        row[:n] = column
        out.append(array_type(row[:n]))
    return out
