"""The files the package ships: the experiments of the repository's ``experiments/`` and the
networks of its ``models/`` (symbolic links in the source tree, copies in the wheel), so an
installed wheel runs with no checkout.

``experiment_path`` resolves an experiment given as a path (as is, when it exists), a path
relative to a checkout (``experiments/quick.toml``) or a bare name (``quick``) to a file. The
Rust core resolves ``models/...`` checkpoints through ``URBANHURO_DATA``, which importing the
package sets to this folder unless it is already set.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Union

#: The package's data folder (``experiments/``, ``models/``).
DATA = Path(__file__).resolve().parent / "data"

os.environ.setdefault("URBANHURO_DATA", str(DATA))


def experiment_path(experiment: Union[str, "os.PathLike[str]"]) -> str:
    """The experiment file ``experiment`` names: the path itself when it exists, else the
    shipped copy (``experiments/quick.toml`` or ``quick`` -> the package's ``quick.toml``)."""
    p = Path(os.fspath(experiment))
    if p.exists():
        return str(p)
    if not p.is_absolute():
        name = p.name if p.suffix == ".toml" else p.name + ".toml"
        shipped = DATA / "experiments" / name
        if shipped.exists():
            return str(shipped)
    known = ", ".join(sorted(f.stem for f in (DATA / "experiments").glob("*.toml")))
    raise ValueError(f"{os.fspath(experiment)}: no such experiment file (shipped: {known})")
