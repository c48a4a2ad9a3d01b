"""Errors raised by the firmware_config package.

A :class:`FirmwareConfigError` is raised for an oscillator setting, radar profile or frequency
plan that cannot be realised (for example a modulation frequency the LTC6906 cannot make). Its
message names the parameter, the value and what is allowed; ``tagdesign``'s command line reports
it as bad input (exit status 2).
"""


class FirmwareConfigError(ValueError):
    """A firmware/radar parameter outside what is possible; the message names field, value and allowed range."""
