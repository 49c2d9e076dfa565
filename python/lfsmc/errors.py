"""The exceptions of lfsmc.

The Rust bindings raise these same classes (pyo3's ``import_exception!``), so the
names and the hierarchy below are part of the interface: do not rename them.
"""

__all__ = [
    "CoincidentFrontPointsError",
    "FileError",
    "InternalError",
    "LfsmcError",
    "MissingExtraError",
    "OutputBusyError",
    "ScenarioError",
    "SimulationError",
]


class LfsmcError(Exception):
    """Root of every lfsmc error."""


class ScenarioError(LfsmcError, ValueError):
    """A scenario (or sweep) file or value breaks a rule; the message is one line naming the key."""


class SimulationError(LfsmcError):
    """A run could not be carried out (raised by the core)."""


class CoincidentFrontPointsError(SimulationError):
    """The two front points coincide (d = 0): the relative state is undefined."""


class FileError(LfsmcError, OSError):
    """A file could not be written (or a path cannot be used); the message is one line naming
    the file and the reason, and says that the previous file, if any, is unchanged."""


class OutputBusyError(FileError):
    """Another process is writing the same output (it holds the output's lock file); the
    message names the holder."""


class MissingExtraError(LfsmcError):
    """A feature needs an optional dependency that is not installed; the message names the
    extra that installs it (README, "Quick start"). ``lfsmc`` exits with 69 for it."""

    @classmethod
    def of(cls, what: str, package: str, extra: str) -> "MissingExtraError":
        """The error for a feature that needs an extra: ``what``: needs ``package``: pip install
        ".[``extra``]" (the README's spelling).

        Parameters
        ----------
        what : str
            The feature that needs it, the message's first words (``"MCAP export"``).
        package : str
            The missing package, as the message names it (``"the mcap package"``).
        extra : str
            The extra of lfsmc that installs it (``"mcap"``).

        Returns
        -------
        MissingExtraError
            The error (not raised).
        """
        return cls(f'{what}: needs {package}: pip install ".[{extra}]"')


class InternalError(LfsmcError):
    """lfsmc broke one of its own invariants (a bug: please report it)."""
