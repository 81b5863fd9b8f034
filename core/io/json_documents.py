"""Workface's own JSON files (cameras, rigs): a ``format`` name and a ``version`` say what a file is."""

import json
import os
from pathlib import Path

from workface.errors import WorkfaceError


def read_document(path: str | os.PathLike, document_format: str, version: int, what: str) -> dict:
    """Read a Workface JSON document, or raise WorkfaceError saying why it is not one.

    Parameters
    ----------
    path : path of the file
    document_format : the expected ``"format"`` value, e.g. ``"workface-rig"``
    version : the supported ``"version"``
    what : how messages name the file, e.g. ``"rig JSON"``
    """
    path = Path(path)
    try:
        document = json.loads(path.read_text())
    except FileNotFoundError as error:
        raise WorkfaceError(f"{what} not found: {path}") from error
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise WorkfaceError(f"{path} is not a {what} file: {error}") from error
    if not isinstance(document, dict) or document.get("format") != document_format:
        raise WorkfaceError(f"{path} is not a {what} file (expected \"format\": \"{document_format}\")")
    if document.get("version") != version:
        raise WorkfaceError(f"{path}: unsupported {what} version {document.get('version')!r}")
    return document
