"""LAPACK's ``dgesv`` and ``dsyevd`` for the planners' compiled code: :mod:`ovf_pin._lapack`."""

from __future__ import annotations

from ovf_pin._lapack import gesv, gesv_vector, syevd_min, syevd_work

__all__ = ["gesv", "gesv_vector", "syevd_min", "syevd_work"]
