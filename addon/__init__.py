"""Workface's Blender add-on: the only package that imports bpy.

It is shaped like Bonsai: operators (``operators_*.py``), panels (``panels.py``) and
properties (``properties.py``) are thin. Operators gather input from the UI, call a plain
function of a module named for what it does (``tagging``, ``step_view``, ``coloring``,
``plan_derivation``, ``photos``, ``simulated_photos``, ``detection_flow``), and report. Those
functions take the IFC model as a small interface (``ifc_model.IfcModel``, like Bonsai's
``tool.Ifc``): the add-on's own model or Bonsai's, chosen in ``model_session`` alone; they are
tested with the bpy module and no UI, and call ``workface.ifc_tools``, ``workface.core`` and
``workface.jobs`` for the work itself. Runs as a legacy add-on on Blender 3.4+ (``bl_info``) and
as an extension on 4.2+ (``blender_manifest.toml``).

Importing the package does not import bpy, so ``workface.addon.simulator`` and the batch script
can be found without it; ``register`` pulls in the Blender modules.

On Blender 3.4 to 4.1 (e.g. Debian's ``blender``), link this folder into the add-ons folder under
a name of its own (``workface`` would hide the package) and enable "Workface"::

    mkdir -p ~/.config/blender/3.4/scripts/addons
    ln -s "$PWD/addon" ~/.config/blender/3.4/scripts/addons/workface_addon

Loaded that way by a Blender whose Python has no Workface, it adds the virtual environment named
in its preferences (or ``$WORKFACE_VENV``, or the checkout's ``.venv``) through ``site_bootstrap.py``
when it is enabled. Without one it registers only its preferences and a panel saying what is
missing (``environment``); the rest registers once the environment is found.
"""

bl_info = {
    "name": "Workface",
    "author": "Workface contributors",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "3D View > Sidebar > Workface",
    "description": "Tag IFC elements with plan steps, import site photos, detect progress, colour the model by it",
    "doc_url": "",
    "category": "Import-Export",
}


def _modules():
    from . import (
        model_session,
        operators_detect,
        operators_model,
        operators_photos,
        operators_plan,
        operators_tasks,
        panels,
        properties,
        ui_lists,
    )

    return properties, model_session, (operators_model, operators_plan, operators_photos, operators_detect,
                                       operators_tasks, ui_lists, panels)


_registered: dict = {"workface": False}


def register():
    from . import environment

    environment.register(on_ready=_register_workface)


def _register_workface():
    """Register what needs Workface's packages: called once they import."""
    properties, model_session, class_modules = _modules()
    import bpy

    properties.register()
    for module in class_modules:
        for cls in module.CLASSES:
            bpy.utils.register_class(cls)
    model_session.register()
    _registered["workface"] = True


def unregister():
    from . import environment

    if _registered["workface"]:
        _unregister_workface()
    environment.unregister()


def _unregister_workface():
    properties, model_session, class_modules = _modules()
    import bpy

    model_session.unregister()
    for module in reversed(class_modules):
        for cls in reversed(module.CLASSES):
            bpy.utils.unregister_class(cls)
    properties.unregister()
    _registered["workface"] = False
