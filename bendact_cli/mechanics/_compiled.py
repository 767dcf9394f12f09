"""What the optional compiled kernels share (numba, extra ``fast``): the ``BENDACT_NO_NUMBA`` switch
and the lazy build with its NumPy fallback.

Kernels: ``elements/_rod_kernel.py`` (Reissner-Simo rod), ``elements/_axial_kernel.py`` (cables,
struts), ``_kinematics_kernel.py`` (finite rotations, chords, force scatter). Each keeps a NumPy
twin as the reference and the fallback."""

from __future__ import annotations

import os


def _switch():
    """A function returning True when ``BENDACT_NO_NUMBA=1``, read at every call (tests and
    benchmarks switch it at run time). ``os.environ.get`` costs as much as a whole compiled loop on a
    small batch (it encodes the key and decodes the value), so the encoded key is looked up in the
    mapping's own dict, which every change through ``os.environ`` (monkeypatch.setenv included)
    updates."""
    try:
        data, key, one = os.environ._data, os.environ.encodekey("BENDACT_NO_NUMBA"), os.environ.encodevalue("1")
        if isinstance(data, dict):
            return lambda: data.get(key) == one
    except Exception:   # noqa: BLE001 - another implementation of os.environ: the public lookup
        pass
    return lambda: os.environ.get("BENDACT_NO_NUMBA", "") == "1"


numba_disabled = _switch()


def njit(fn):
    """``numba.njit`` with the kernels' settings (cached on disk, no fastmath: the compiled loops
    repeat the NumPy twins' operations in the same order, so their results are the same bits)."""
    import numba

    return numba.njit(cache=True, fastmath=False, nogil=True)(fn)


class LazyKernel:
    """``kernel()`` -> the compiled object made by ``build()`` on first use, or None: numba missing,
    ``BENDACT_NO_NUMBA=1``, or the build failed (any import / build problem means: use NumPy)."""

    def __init__(self, build):
        self._build = build
        self._built = None

    def __call__(self):
        if numba_disabled():
            return None
        if self._built is None:
            try:
                self._built = self._build()
            except Exception:   # noqa: BLE001 - the NumPy twin is always there
                self._built = False
        return self._built or None
