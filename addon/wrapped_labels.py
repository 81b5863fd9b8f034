"""Long text in a sidebar: a label cuts a line off at the panel's edge, so long text goes in short lines.

Imports nothing of Workface, so the panel that says the environment is missing can use it too.
"""

import textwrap

#: Characters per line that fit Blender's default sidebar width with an icon in front.
WRAP_CHARACTERS = 26


def draw_wrapped(layout, text: str, icon: str = "NONE") -> None:
    """``text`` as labels of a few words each, ``icon`` before the first, aligned after it."""
    column = layout.column(align=True)
    for index, line in enumerate(textwrap.wrap(text, WRAP_CHARACTERS)):
        column.label(text=line, icon=icon if index == 0 else ("BLANK1" if icon != "NONE" else "NONE"))
