"""The IFC model the add-on opens itself, when Bonsai is not there: an :class:`~workface.addon.ifc_model.IfcModel`.

The model opened by the Open IFC operator is held here for the session; its path is stored in
the scene (``workface.ifc_path``), so a saved .blend reopens it. Its elements are the mesh
objects ``scene_import`` made, each carrying its GlobalId in ``workface.global_id``.
"""

import os

import bpy

from workface.ifc_tools import elements as ifc_elements
from workface.ifc_tools import model_io

from . import scene_import, tag_sync
from .ifc_model import IfcModel
from .ui_progress import WindowManagerProgress


class OwnModel(IfcModel):
    owns_objects = True

    def __init__(self):
        self._model = None
        self._path: str | None = None

    def get(self, scene):
        path = self.get_path(scene)
        if self._model is not None and self._path == path:
            return self._model
        if path and os.path.isfile(path):
            self._hold(model_io.open_ifc(path), path)
            tag_sync.sync_model_from_objects(self, scene)
            return self._model
        return None

    def loaded(self):
        return self._model

    def get_path(self, scene) -> str | None:
        return bpy.path.abspath(scene.workface.ifc_path) if scene.workface.ifc_path else None

    def get_entity(self, obj):
        global_id = obj.workface.global_id
        if not global_id or self._model is None:
            return None
        try:
            return self._model.by_guid(global_id)
        except RuntimeError:
            return None

    def element_objects(self, scene) -> list:
        return [o for o in scene.objects if o.workface.global_id]

    def objects_by_global_id(self, scene) -> dict:
        return {o.workface.global_id: o for o in self.element_objects(scene)}

    def load(self, context, path: str) -> tuple[int, int]:
        """Open ``path`` and make one object per element with geometry, replacing an earlier import."""
        scene = context.scene
        with WindowManagerProgress(context.window_manager) as progress:
            model = model_io.open_ifc(path)
            element_set = ifc_elements.load_elements(model, progress=progress)
            scene_import.remove_imported(scene)
            objects = scene_import.import_elements(scene, element_set, progress=progress)
        self._use_file(scene, model, path)
        return len(objects), len(element_set.without_geometry)

    def forget(self) -> None:
        """Drop the model held for the session (another .blend was loaded, or the add-on is disabled)."""
        self._hold(None, None)

    def _saved_as(self, scene, model, path: str) -> None:
        self._use_file(scene, model, path)

    def _use_file(self, scene, model, path: str) -> None:
        scene.workface.ifc_path = path
        self._hold(model, bpy.path.abspath(path))

    def _hold(self, model, path: str | None) -> None:
        self._model, self._path = model, path
