"""Install the extension zip into the bpy module's user extension repository and enable it.

Run with the bpy module (not Debian's blender, which predates extensions):
``python tests/blender/install_extension.py ZIP``, with ``BLENDER_USER_RESOURCES`` pointing at a
scratch folder so that the user's own Blender configuration is left alone. Prints one line per
check and exits 1 on the first failure.
"""

import sys
from pathlib import Path

import bpy


def main(zip_path: str) -> int:
    result = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
    print("install:", result)
    enabled = [key for key in bpy.context.preferences.addons.keys() if key.endswith(".workface")]
    print("enabled:", enabled)
    site_packages = Path(bpy.utils.user_resource("EXTENSIONS", path=".local"))
    installed_wheel = sorted(p.name for p in site_packages.glob("lib/python*/site-packages/workface*"))
    print("wheel contents:", installed_wheel)
    registered = hasattr(bpy.types.Scene, "workface") and hasattr(bpy.types, "WORKFACE_PT_model")
    print("registered:", registered)
    return 0 if result == {"FINISHED"} and enabled and installed_wheel and registered else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[-1]))
