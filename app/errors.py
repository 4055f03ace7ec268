"""Which exceptions are the user's to fix (bad input) rather than bugs.

Domain packages raise subclasses of :class:`ValueError` (or :class:`LookupError`) with a
message a user can act on; the CLI prints them as one line, the API turns them into RFC 9457
problem+json 4xx responses. Anything else is a bug.
"""

from __future__ import annotations


class MissingExtraError(RuntimeError):
    """An optional extra a CLI command needs is not installed; the message says how to install
    it. The CLI prints it as one line (exit code 2); the HTTP service never needs an extra."""


def is_user_error(exc: BaseException) -> bool:
    return isinstance(exc, (ValueError, LookupError, FileNotFoundError))
