"""Reference governors: the polynomial-constraint governor of the paper and the classic scalar one."""

from __future__ import annotations

from refgov.core.governors.polynomial import GovernorStep, PolynomialReferenceGovernor
from refgov.core.governors.scalar import ScalarReferenceGovernor

__all__ = ["GovernorStep", "PolynomialReferenceGovernor", "ScalarReferenceGovernor"]
