"""The Python environment the add-on needs, and what the user sees while it is missing.

A Blender whose own Python lacks Workface's packages (Debian's ``blender``) finds them in a
virtual environment (``site_bootstrap``). Enabling the add-on without one must not end Blender:
the add-on then registers only its preferences, where the environment's path is set, and a
Workface panel saying what is missing; once the environment is found (the path typed, or
*Find Environment* after ``make setup``), the rest of the add-on registers. This module imports
bpy and the standard library only.
"""

import importlib
import os
from collections.abc import Callable

import bpy
from bpy.props import StringProperty

from . import site_bootstrap
from .wrapped_labels import draw_wrapped

ADDON_PACKAGE = __package__
_state: dict = {"problem": None, "on_ready": None}


def problem() -> str | None:
    """What is missing for Workface to run, or None when its packages import."""
    return _state["problem"]


def preferences(context=None):
    """The add-on's preferences, or None where Blender keeps none for it (the bpy module, first enabling)."""
    addon = (context or bpy.context).preferences.addons.get(ADDON_PACKAGE)
    return addon.preferences if addon is not None else None


def find_workface(context=None) -> str | None:
    """Make ``workface`` importable from the preferred environment; return what is missing, or None."""
    try:
        importlib.import_module("workface")
        return None
    except ImportError:
        pass
    prefs = preferences(context)
    preferred = prefs.venv_path if prefs is not None and prefs.venv_path else None
    missing = site_bootstrap.missing_environment(preferred)
    if missing is None and preferred is not None:
        # The site simulator's worker processes find the environment through the variable.
        os.environ[site_bootstrap.ENVIRONMENT_VARIABLE] = str(site_bootstrap.find_venv(preferred))
    if missing is None:
        importlib.invalidate_caches()
        try:
            importlib.import_module("workface")
        except ImportError as error:
            missing = f"the environment has no workface package ({error}): run `make setup` in the checkout"
    return missing


def retry(context=None) -> str | None:
    """Look for the environment again; once found, register the rest of the add-on. Returns what is missing."""
    if _state["problem"] is None:
        return None
    missing = find_workface(context)
    _state["problem"] = missing
    if missing is None and _state["on_ready"] is not None:
        _state["on_ready"]()
    return missing


def _venv_path_changed(self, context):
    retry(context)


class WorkfacePreferences(bpy.types.AddonPreferences):
    """Where Workface's Python environment is, for a Blender whose Python does not have it."""

    bl_idname = ADDON_PACKAGE

    venv_path: StringProperty(
        name="Environment", subtype="DIR_PATH", update=_venv_path_changed,
        description="Folder of the virtual environment with Workface's packages (the checkout's .venv); "
                    f"empty = ${site_bootstrap.ENVIRONMENT_VARIABLE} or the checkout's .venv",
    )

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "venv_path")
        missing = problem()
        if missing is None:
            layout.label(text="Workface's packages are found", icon="CHECKMARK")
        else:
            row = layout.row()
            row.alert = True
            row.label(text=missing, icon="ERROR")


class WORKFACE_OT_find_environment(bpy.types.Operator):
    """Look for Workface's Python environment again (after `make setup`, or a new path)"""

    bl_idname = "workface.find_environment"
    bl_label = "Find Environment"

    @classmethod
    def poll(cls, context):
        return problem() is not None

    def execute(self, context):
        missing = retry(context)
        if missing is not None:
            self.report({"ERROR"}, missing)
            return {"CANCELLED"}
        self.report({"INFO"}, "Workface's environment found")
        return {"FINISHED"}


class WORKFACE_PT_environment(bpy.types.Panel):
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Workface"
    bl_label = "Setup"
    bl_idname = "WORKFACE_PT_environment"

    @classmethod
    def poll(cls, context):
        return problem() is not None

    def draw(self, context):
        layout = self.layout
        draw_wrapped(layout, "Workface cannot find its Python packages:", icon="ERROR")
        draw_wrapped(layout, problem())
        prefs = preferences(context)
        if prefs is not None:
            layout.prop(prefs, "venv_path", text="")
        else:
            draw_wrapped(layout, "Save the preferences once, then set the environment here", icon="INFO")
        draw_wrapped(layout, f"or set {site_bootstrap.ENVIRONMENT_VARIABLE} before starting Blender", icon="INFO")
        layout.operator("workface.find_environment", icon="FILE_REFRESH")
        layout.operator("preferences.addon_show", text="Preferences", icon="PREFERENCES").module = ADDON_PACKAGE


CLASSES = (WorkfacePreferences, WORKFACE_OT_find_environment, WORKFACE_PT_environment)


def register(on_ready: Callable[[], None]) -> str | None:
    """Register the preferences and the setup panel; call ``on_ready`` now or once the environment is found.

    Returns what is missing, or None when ``on_ready`` has run.
    """
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    _state["on_ready"] = on_ready
    _state["problem"] = find_workface()
    if _state["problem"] is None:
        on_ready()
    return _state["problem"]


def unregister() -> None:
    _state["on_ready"] = None
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
