"""Work on Bonsai's loaded IFC when Bonsai is enabled.

Bonsai is detected as ifcsverchok detects it: an enabled add-on whose key is ``bonsai``
(legacy add-on) or ends in ``.bonsai`` (extension, e.g. ``bl_ext.user_default.bonsai``).
Its public tool API is then used to reach the model and to map objects to entities:
``tool.Ifc.get()``, ``tool.Ifc.get_entity(obj)`` and ``tool.Ifc.get_object(entity)``.
Nothing of Bonsai is copied here. Bonsai is not installed where the test suite runs, so this
path is exercised only where Bonsai is present.
"""

import importlib

import bpy


def bonsai_addon_key() -> str | None:
    """The key of the enabled Bonsai add-on, or None when Bonsai is not enabled."""
    for key in bpy.context.preferences.addons.keys():
        if key == "bonsai" or key.endswith(".bonsai"):
            return key
    return None


def is_bonsai_enabled() -> bool:
    return bonsai_addon_key() is not None


def _ifc_tool():
    key = bonsai_addon_key()
    if key is None:
        return None
    return importlib.import_module(f"{key}.tool").Ifc


def bonsai_model():
    """Bonsai's loaded ``ifcopenshell.file``, or None (Bonsai absent or no IFC loaded)."""
    tool = _ifc_tool()
    return tool.get() if tool else None


def entity_for_object(obj):
    tool = _ifc_tool()
    return tool.get_entity(obj) if tool else None


def object_for_entity(entity):
    tool = _ifc_tool()
    return tool.get_object(entity) if tool else None
