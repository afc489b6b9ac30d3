"""Exceptions of rotordaq: every one is a :class:`rotordaq.Error`, and also
the built-in class a caller would catch for that kind of failure. The
message is the library's, naming the file (and the key, line or topic)."""


class Error(Exception):
    """Base class of every error rotordaq raises."""


class NotFoundError(Error, FileNotFoundError):
    """A file (log, config, sweep, mapping) that does not exist, or a config
    name that is neither a file nor an embedded config."""


class FileError(Error, OSError):
    """A file that exists but cannot be read or written."""


class ConfigError(Error, ValueError):
    """A config, sweep or option value that is not acceptable (the message
    names the file, key and line, or the keyword argument)."""


class DataError(Error, ValueError):
    """The content of a log or recording is not what its format requires."""


class SimulationError(Error, RuntimeError):
    """The solver failed (e.g. diverged) on a valid config."""


class RotordaqWarning(UserWarning):
    """A warning of the library (a damaged chunk skipped, an import note)."""
