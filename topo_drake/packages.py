"""Where Drake finds the models topo-drake loads: one PackageMap set-up for every parser.

Two packages matter:

- ``topo_drake_models``: the models shipped in this package (``topo_drake/models``: the
  Barrett hand, the built-in objects), found with ``importlib.resources``.
- ``drake_models``: Drake's own model package (KUKA iiwa, Schunk WSG 50). Drake knows it as
  a remote package and downloads it on first use. On a machine without network access, set
  ``TOPO_DRAKE_DRAKE_MODELS`` to a local copy (a folder with the package's ``package.xml``);
  it then replaces the remote entry, and ``package://drake_models/...`` URLs resolve there.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from topo_drake.errors import InputError

PACKAGE_NAME = "topo_drake_models"
DRAKE_MODELS = "drake_models"
DRAKE_MODELS_ENV = "TOPO_DRAKE_DRAKE_MODELS"


def models_dir() -> Path:
    """The folder of the ``topo_drake_models`` package (``topo_drake/models``)."""
    return Path(str(resources.files("topo_drake") / "models"))


def local_drake_models() -> Path | None:
    """The local copy of ``drake_models`` named by ``TOPO_DRAKE_DRAKE_MODELS`` (None: Drake's
    remote package). InputError when the variable names a folder without a package.xml."""
    value = os.environ.get(DRAKE_MODELS_ENV, "").strip()
    if not value:
        return None
    path = Path(value).expanduser()
    if not (path / "package.xml").is_file():
        raise InputError(
            f"{DRAKE_MODELS_ENV}={value}: no package.xml in that folder "
            "(it must hold a copy of Drake's drake_models package)"
        )
    return path


def configure_package_map(package_map) -> None:
    """Register topo-drake's packages on a Drake ``PackageMap`` (idempotent)."""
    if not package_map.Contains(PACKAGE_NAME):
        package_map.Add(PACKAGE_NAME, str(models_dir()))
    local = local_drake_models()
    if local is not None:
        if package_map.Contains(DRAKE_MODELS):
            package_map.Remove(DRAKE_MODELS)  # the remote entry, or an earlier local one
        package_map.AddPackageXml(str(local / "package.xml"))
