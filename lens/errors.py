"""Errors raised by the lens package.

A :class:`LensError` is raised for a lens that cannot be built or analysed (for example an
aperture wider than the sphere allows). Its message names the parameter, the value and what is
allowed; ``tagdesign``'s command line reports it as bad input (exit status 2).
"""


class LensError(ValueError):
    """A lens parameter outside what can be built; the message names field, value and allowed range."""
