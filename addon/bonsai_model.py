"""Bonsai's loaded IFC and Bonsai's objects, when Bonsai is enabled: an :class:`~workface.addon.ifc_model.IfcModel`.

Bonsai is detected as ifcsverchok detects it: an enabled add-on whose key is ``bonsai``
(legacy add-on) or ends in ``.bonsai`` (extension, e.g. ``bl_ext.user_default.bonsai``).
Its public tool API is then used to reach the model and to map objects to entities:
``tool.Ifc.get()``, ``tool.Ifc.get_path()``, ``tool.Ifc.get_entity(obj)`` and
``tool.Ifc.get_object(entity)``. Nothing of Bonsai is copied here. Bonsai opens and saves its
file and makes the objects; the add-on only reads and writes the Workface tags. Bonsai is not
installed where the test suite runs, so this class is exercised only where Bonsai is present.
"""

import importlib

import bpy

from workface.errors import WorkfaceError
from workface.ifc_tools.elements import physical_elements

from . import tag_sync
from .ifc_model import IfcModel


def bonsai_addon_key() -> str | None:
    """The key of the enabled Bonsai add-on, or None when Bonsai is not enabled."""
    for key in bpy.context.preferences.addons.keys():
        if key == "bonsai" or key.endswith(".bonsai"):
            return key
    return None


class BonsaiModel(IfcModel):
    owns_objects = False

    def __init__(self, addon_key: str):
        self._tool = importlib.import_module(f"{addon_key}.tool").Ifc

    def get(self, scene):
        return self._tool.get()

    def loaded(self):
        return self._tool.get()

    def get_path(self, scene) -> str | None:
        return self._tool.get_path() or None

    def get_entity(self, obj):
        return self._tool.get_entity(obj)

    def element_objects(self, scene) -> list:
        model = self._tool.get()
        if model is None:
            return []
        objects = (self._tool.get_object(entity) for entity in physical_elements(model))
        return [obj for obj in objects if obj is not None and scene.objects.get(obj.name) == obj]

    def objects_by_global_id(self, scene) -> dict:
        return {self._tool.get_entity(o).GlobalId: o for o in self.element_objects(scene)}

    def load(self, context, path: str) -> tuple[int, int]:
        """Read the Workface tags of Bonsai's loaded model onto Bonsai's objects (``path`` is Bonsai's business)."""
        model = self._tool.get()
        if model is None:
            raise WorkfaceError("Bonsai is enabled but has no IFC loaded: load it in Bonsai first")
        return tag_sync.read_tags_into_objects(self, context.scene, model), 0

    def _saved_as(self, scene, model, path: str) -> None:
        """Bonsai keeps its own file: saving a copy through Workface does not move it."""
