"""Errors a user sees.  The CLI prints their message, never a traceback."""


class FlecsphError(Exception):
    """Base of every error that reaches the user as a plain message."""


class RegistryError(FlecsphError):
    """A plugin registered something invalid (duplicate kind, wrong slot)."""


class UnknownComponentError(FlecsphError, KeyError):
    """A kind that no installed plugin provides."""

    def __str__(self):  # KeyError would quote the message
        return self.args[0] if self.args else ""


class ConfigError(FlecsphError):
    """A parameter file or --set override that does not validate."""


class ParticleError(ValueError):
    """A core routine found a bad particle; ``index`` is its position in the arrays
    the routine was given, so a caller that knows the ids can name the particle."""

    def __init__(self, message: str, index: int):
        super().__init__(message)
        self.index = int(index)
