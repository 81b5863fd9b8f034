"""Sparse models that travel between Dask workers.

A capture's reconstruct stage and its align stage may run on different workers, so the
``ReconstructionResult`` between them is pickled; its ``pycolmap.Reconstruction`` has no pickle
support of its own. Registered here (:mod:`copyreg`), it travels as the bytes of its COLMAP binary
files and is read back from them on the other side. Importing this module registers it.
"""

import copyreg
import tempfile
from pathlib import Path

import pycolmap


def reconstruction_files(reconstruction: pycolmap.Reconstruction) -> dict[str, bytes]:
    """The COLMAP binary files of ``reconstruction``: name -> content."""
    with tempfile.TemporaryDirectory(prefix="workface-model-") as folder:
        reconstruction.write_binary(folder)
        return {path.name: path.read_bytes() for path in Path(folder).iterdir()}


def reconstruction_from_files(files: dict[str, bytes]) -> pycolmap.Reconstruction:
    """The ``pycolmap.Reconstruction`` whose binary files are ``files`` (see :func:`reconstruction_files`)."""
    with tempfile.TemporaryDirectory(prefix="workface-model-") as folder:
        for name, content in files.items():
            (Path(folder) / name).write_bytes(content)
        reconstruction = pycolmap.Reconstruction()
        reconstruction.read_binary(folder)
        return reconstruction


def _reduce_reconstruction(reconstruction: pycolmap.Reconstruction):
    return reconstruction_from_files, (reconstruction_files(reconstruction),)


copyreg.pickle(pycolmap.Reconstruction, _reduce_reconstruction)
