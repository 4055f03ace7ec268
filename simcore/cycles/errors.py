"""Errors of drive cycles: invariant violations, unreadable files, unknown names.

They are defined with simcore's other errors a user can act on (:mod:`simcore.errors`: one
base class, each subclass with its problem type) and re-exported here.
"""

from __future__ import annotations

from simcore.errors import CycleError, CycleFileError, UnknownCycleError

__all__ = ["CycleError", "CycleFileError", "UnknownCycleError"]
