"""The exceptions cuffsim raises. The Rust half builds them; they are defined here so that
their attributes are documented and typed."""

from __future__ import annotations


class StudyError(ValueError):
    """A study that cannot be run as written (the command line's exit code 2).

    Attributes:
        file: the study file (``<dict>`` in ``base_dir`` for a study built from a dict).
        line, column: 1-based place in the file, or None when the error has no place there
            (a study built from a dict, a value set with ``Study.set``).
        key: the dotted study path the error is about (``bladders.initial_thickness``), or
            None when none applies.
        message: what is wrong and what was expected.
    """

    def __init__(
        self,
        text: str,
        file: str,
        line: int | None,
        column: int | None,
        key: str | None,
        message: str,
    ) -> None:
        super().__init__(text)
        self.file = file
        self.line = line
        self.column = column
        self.key = key
        self.message = message


class RunError(RuntimeError):
    """A run that failed on valid input (the command line's exit code 1): a solver that did
    not converge, a bladder squeezed flat, a folder that cannot be written."""
