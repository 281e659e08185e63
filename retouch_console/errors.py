"""The project's own error types.

Every error a user can cause (a bad file, a refused action) is a :class:`RetouchError` whose
message is one line naming the thing and the problem. Entry points print it as ``error: ...``
and exit with status 2; the console shows it as a notification and keeps running.
"""


class RetouchError(Exception):
    """Base of every error this project raises on purpose."""


class ConfigError(RetouchError):
    """A robot description, configuration or profile file is missing or malformed."""


class RecordingError(RetouchError):
    """A recording file is missing, malformed or refused."""


class RefusedError(RetouchError):
    """An action that cannot be done now (for example Play while recording)."""


class HardwareError(RetouchError):
    """The servo bus or a servo is missing, misconfigured or failed."""
