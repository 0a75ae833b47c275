"""The exception for bad input (defined in Python so it pickles and subclasses cleanly)."""

from __future__ import annotations

from typing import Optional


class ConfigError(ValueError):
    """Bad input: an unknown key, a wrong type, a value out of range, an
    unreadable file, a wrong dtype or ragged design columns.

    ``str(error)`` is ``"origin:line: message"`` (as far as known), the way
    the command line prints it; ``message`` is the command line's message
    for the same mistake, ``origin`` where it came from (a file, ``--set``,
    ``Scenario(key=value)``, ``designs["key"][row]``) and ``line`` the
    1-based line in a file.
    """

    def __init__(self, message: str, origin: Optional[str] = None, line: Optional[int] = None):
        self.message = message
        self.origin = origin
        self.line = line
        if origin is not None and line is not None:
            text = f"{origin}:{line}: {message}"
        elif origin is not None:
            text = f"{origin}: {message}"
        else:
            text = message
        super().__init__(text)

    def __reduce__(self):
        return (type(self), (self.message, self.origin, self.line))
