"""The one failure a run reports with an exit code of its own (the CLI's exit-code rule: fwexp.cli),
and the one line an error is reported in."""


class RunFailed(RuntimeError):
    """A run that failed on its own, not on bad input: its ``exit_code`` ends the process (1)."""

    exit_code = 1


def one_line(exc: BaseException) -> str:
    """The most specific message of an exception chain, with OmegaConf's full_key kept."""
    while exc.__cause__ is not None and str(exc.__cause__):
        exc = exc.__cause__
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    key = next((ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("full_key:")), None)
    head = lines[0] if lines else type(exc).__name__
    return f"{key}: {head}" if key and key not in head else head
