"""Errors a user can fix: printed as one clear message, exit code 2, no traceback."""

from __future__ import annotations

MAX_VALUE_CHARS = 120


class UserError(Exception):
    """Bad usage, bad input or an unusable environment; the message says what and where."""

    exit_code = 2


class ConfigError(UserError):
    """A config file problem: which file, which key, the bad value, what was expected."""

    def __init__(self, file: str, key: str, problem: str, value: object = None, expected: str = ""):
        self.file = str(file)
        self.key = key
        self.problem = problem
        self.value = value
        self.expected = expected
        parts = [f"{self.file}: {key}: {problem}"]
        if value is not None:
            try:
                text = repr(value)
            except RecursionError:
                text = "<a deeply nested value>"
            if len(text) > MAX_VALUE_CHARS:  # one line, even for a huge value
                text = text[: MAX_VALUE_CHARS - 4] + " ..."
            parts.append(f"got {text}")
        if expected:
            parts.append(f"expected {expected}")
        super().__init__("; ".join(parts))
