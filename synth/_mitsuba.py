"""The project's one guarded import of ``mitsuba`` (Mitsuba 3), with the variant choice.

Only the IR renderer imports Mitsuba, through :func:`import_mitsuba` inside the functions that
render, so the rest of the project imports without it. ``auto`` picks ``cuda_ad_rgb`` when
Dr.Jit finds a CUDA device, else ``llvm_ad_rgb``; the film stores luminance, and every IR
material is grey, so the three channels are alike. The single-band ``*_mono`` variants give
the same images and are not reliably faster (``bench/active_stereo.py`` on 2 CPU cores, mono
over RGB time per IR pair, four runs: 0.92-1.03 at 640x360, 0.58-1.23 at 1280x720);
``scalar_rgb`` needs no LLVM at all.
"""

from __future__ import annotations

from types import ModuleType

VARIANTS = ("auto", "llvm_ad_mono", "llvm_ad_rgb", "cuda_ad_mono", "cuda_ad_rgb", "scalar_rgb")


def import_mitsuba(variant: str = "auto") -> ModuleType:
    """Import ``mitsuba``, set ``variant`` (see the module docstring) and return the module.

    Raises:
        ImportError: Mitsuba is not installed, or the variant cannot run here (for the
            ``llvm_*`` variants: no LLVM library; for ``cuda_*``: no CUDA device).
    """
    if variant not in VARIANTS:
        raise ValueError(f"Mitsuba variant {variant!r} is not one of {VARIANTS}")
    try:
        import drjit as dr
        import mitsuba as mi
    except ImportError as e:
        raise ImportError(
            "mitsuba is needed for the active-stereo simulator: pip install mitsuba==3.9.1 "
            f"(the llvm_* variants need an LLVM library, e.g. Debian's libllvm19): {e}"
        ) from e
    if variant == "auto":
        variant = "cuda_ad_rgb" if dr.has_backend(dr.JitBackend.CUDA) else "llvm_ad_rgb"
    backend = {"llvm": dr.JitBackend.LLVM, "cuda": dr.JitBackend.CUDA}.get(variant[:4])
    if backend is not None and not dr.has_backend(backend):
        missing = (
            "CUDA device"
            if variant.startswith("cuda")
            else "LLVM library (install libllvm19 or set DRJIT_LIBLLVM_PATH)"
        )
        raise ImportError(f"Mitsuba variant {variant!r} cannot run here: Dr.Jit finds no {missing}")
    if mi.variant() != variant:
        mi.set_variant(variant)
    return mi
