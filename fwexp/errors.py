"""The one failure a run reports with an exit code of its own (the CLI's exit-code rule: fwexp.cli)."""


class RunFailed(RuntimeError):
    """A run that failed on its own, not on bad input: its ``exit_code`` ends the process (1)."""

    exit_code = 1
