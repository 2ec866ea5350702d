"""Diagnostics for any operator: consistency, symmetry, negative semi-definiteness."""

from .fem import consistency_residuals, max_symmetric_eigenvalue, symmetry_defect

__all__ = ["consistency_residuals", "max_symmetric_eigenvalue", "symmetry_defect"]
