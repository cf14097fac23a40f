"""The project's own errors: what the command line reports as one line.

Every error a user's input or environment can cause derives from
:class:`ZmpgaitError`; anything else reaching the command line is a bug and
keeps its traceback.
"""

from __future__ import annotations


class ZmpgaitError(Exception):
    """A user-facing error: bad input, an unusable file or folder, a missing library."""


class ParameterError(ZmpgaitError, ValueError):
    """A parameter (gait, config, command line, file) with a wrong name, type or value."""


class SetupError(ZmpgaitError, OSError):
    """The machine lacks what a command needs: a display, an OpenGL backend, a
    valid ``MUJOCO_GL`` (an environment error, said whole on one line)."""


def shown(text: str) -> str:
    """``text`` safe to print on a terminal: control and format characters
    (escape sequences, carriage returns, bidirectional overrides: what a file
    could carry to rewrite the screen) shown escaped, as ``\\x1b`` or ``\\u202e``;
    newlines and tabs kept."""
    import unicodedata

    out = []
    for ch in text:
        if ch in "\n\t" or unicodedata.category(ch) not in ("Cc", "Cf"):
            out.append(ch)
        else:
            code = ord(ch)
            out.append(f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}")
    return "".join(out)
