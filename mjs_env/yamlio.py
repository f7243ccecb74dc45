"""Reading the project's YAML files (scenario files, sweep configs, hyperparameter files).

One reader, so that every file is parsed the same way (``yaml.safe_load``: no arbitrary objects) and
every caller turns a missing file and a syntax error into its own error, which names its file and
its kind (a :class:`~mjs_env.scenario.ScenarioFileError`, a sweep's ``ValueError``, ...).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["read_yaml"]


def read_yaml(path: str | Path, missing: Callable[[Path], Exception],
              invalid: Callable[[Path, Exception], Exception]) -> Any:
    """The parsed content of the YAML file ``path``.

    Parameters
    ----------
    path : str or Path
        The file.
    missing : callable
        ``path -> exception`` raised when there is no such file.
    invalid : callable
        ``(path, yaml.YAMLError) -> exception`` raised (from the YAML error) when the text is not valid
        YAML.

    Returns
    -------
    Any
        What ``yaml.safe_load`` returns: a mapping, a list, a scalar or None for an empty file.
    """
    import yaml

    p = Path(path)
    if not p.is_file():
        raise missing(p)
    try:
        return yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise invalid(p, exc) from exc
