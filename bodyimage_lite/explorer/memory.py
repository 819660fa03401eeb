"""Giving a kernel's freed memory back to the system, for a server of many pages.

A refresh or a two-joint map frees its arrays when it is done, but glibc's allocator keeps the freed
pages for the process: 25-35 MiB a kernel after the widgets are built or a map is computed, memory
that no page uses and the next student's page cannot have. :func:`release_memory` hands them back
(glibc's ``malloc_trim``, under 2 ms); elsewhere (macOS, Windows, a C library without it) it does nothing.
"""

from __future__ import annotations

import ctypes


def _malloc_trim():
    """glibc's ``malloc_trim``, or None where the C library has none."""
    try:
        return ctypes.CDLL("libc.so.6").malloc_trim
    except (OSError, AttributeError):
        return None


_MALLOC_TRIM = _malloc_trim()


def release_memory() -> None:
    """Return the C heap's free pages to the system (nothing where glibc is not the C library)."""
    if _MALLOC_TRIM is not None:
        _MALLOC_TRIM(0)
