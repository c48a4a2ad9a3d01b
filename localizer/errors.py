"""Errors raised by the localizer package.

A :class:`LocalizerError` is raised for input the localizer cannot use: a capture file that is
missing, of an unknown version or malformed, a port that cannot be opened, an unknown scenario.
Its message names the file or field, the value and what is allowed; ``tagdesign``'s command line
reports it as bad input (exit status 2).
"""


class LocalizerError(ValueError):
    """Unusable localizer input; the message names the file or field, the value and what is allowed."""
