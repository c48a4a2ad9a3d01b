"""Errors raised by the pixel_array package.

A :class:`ArrayError` is raised for a grid, patch, switch or board that cannot be built. Its message
names the parameter, the value and what is allowed; ``tagdesign``'s command line reports it as bad
input (exit status 2).
"""


class ArrayError(ValueError):
    """A pixel-array parameter outside what can be built; the message names field, value and allowed range."""
