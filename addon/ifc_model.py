"""The IFC model the add-on works on, as one small interface, like Bonsai's ``tool.Ifc``.

Two implementations: :class:`~workface.addon.own_model.OwnModel`, the model the add-on opens
itself and the objects ``scene_import`` makes for its elements, and
:class:`~workface.addon.bonsai_model.BonsaiModel`, Bonsai's loaded model and Bonsai's objects.
:func:`workface.addon.model_session.current` chooses between them; everything else in the add-on
is written against :class:`IfcModel` and never asks which one it has.

Tags live in two places: each object's ``workface.step`` / ``workface.material`` and the IFC's
``Workface_Plan`` pset / material association. The object properties are the truth, because
Blender's undo restores them; the IFC follows them (:mod:`workface.addon.tag_sync`).
"""

import abc
from pathlib import Path

from workface.errors import WorkfaceError
from workface.ifc_tools import model_io

from . import tag_sync


class IfcModel(abc.ABC):
    """The ``ifcopenshell.file`` in use and the Blender objects that stand for its elements."""

    #: True when the add-on opens and saves the file and makes the element objects itself;
    #: False when another add-on (Bonsai) does, and the add-on only reads and writes tags.
    owns_objects: bool

    @abc.abstractmethod
    def get(self, scene):
        """The ``ifcopenshell.file`` in use, or None when no IFC is open (reading it if need be)."""

    @abc.abstractmethod
    def loaded(self):
        """The ``ifcopenshell.file`` already in memory, or None; never reads a file."""

    @abc.abstractmethod
    def get_path(self, scene) -> str | None:
        """Absolute path of the IFC file, or None when it has none yet."""

    @abc.abstractmethod
    def get_entity(self, obj):
        """The IFC entity ``obj`` stands for, or None."""

    @abc.abstractmethod
    def element_objects(self, scene) -> list:
        """The scene's objects that stand for IFC elements."""

    @abc.abstractmethod
    def objects_by_global_id(self, scene) -> dict:
        """GlobalId -> object, for the objects of :meth:`element_objects`."""

    @abc.abstractmethod
    def load(self, context, path: str) -> tuple[int, int]:
        """Open the model (``path``, where the add-on opens files) and tag its objects.

        Returns (element objects, elements without geometry).
        """

    @abc.abstractmethod
    def _saved_as(self, scene, model, path: str) -> None:
        """What follows saving ``model`` as ``path`` (the add-on's own model is then that file)."""

    def require(self, scene):
        """:meth:`get`, or WorkfaceError telling the user to open a model."""
        model = self.get(scene)
        if model is None:
            raise WorkfaceError("no IFC model is open: open one in the Workface > Model panel")
        return model

    def save(self, scene, path: str, keep_backup: bool = True) -> Path:
        """Write the objects' tags into the model and save it as ``path`` atomically (previous file as .bak)."""
        model = self.require(scene)
        tag_sync.sync_model_from_objects(self, scene)
        saved = model_io.save_ifc_atomic(model, path, backup=keep_backup)
        self._saved_as(scene, model, path)
        return saved
