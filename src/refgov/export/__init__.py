"""The online governor exported as dependency-free C for flight controllers (docs/embedded.md).

:func:`generate_c` turns a set (an :class:`refgov.quadrotor.design.EnvelopeDesign`, or any set
object with the fields of :class:`ExportSet`) into ``refgov_governor.h``, ``refgov_governor.c``
and ``manifest.json``; :func:`write_c_export` writes them atomically. In float32 the exported
governor is sound in exact arithmetic (:mod:`refgov.export.rounding`); in float64 it gives the
Python governor's answers. :mod:`refgov.export.build` compiles an export with the host ``cc``
and flies it through ctypes (``refgov simulate --backend c``); :mod:`refgov.export.verify`
cross-compiles it for a Cortex-M7 and counts its instructions on QEMU.

May import :mod:`refgov.base`, :mod:`refgov.io`, :mod:`refgov.core` and :mod:`refgov.quadrotor`.
"""

from __future__ import annotations

from refgov.export.c import (
    HEADER_NAME,
    MANIFEST_NAME,
    PRECISIONS,
    SOURCE_NAME,
    CExport,
    generate_c,
    write_c_export,
)
from refgov.export.fields import ExportSet

__all__ = [
    "HEADER_NAME",
    "MANIFEST_NAME",
    "PRECISIONS",
    "SOURCE_NAME",
    "CExport",
    "ExportSet",
    "generate_c",
    "write_c_export",
]
