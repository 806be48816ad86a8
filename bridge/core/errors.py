"""Errors a user can meet. Each carries one sentence saying what was wrong and how to fix it.

The command line prints ``str(error)`` on one line and exits non-zero; no traceback is shown for
these expected failures.
"""


class BridgeError(Exception):
    """A failure the user can fix (bad file, bad flag, missing device)."""


class ConfigError(BridgeError):
    """A command-line flag, URL or configuration value is wrong."""


class CalibrationError(BridgeError):
    """A calibration file is missing, unreadable or implausible."""


class CsvFormatError(BridgeError):
    """A load recording (CSV) is malformed; the message names the file and line."""
