"""Jobs: the steps that tie IFC reading (ifc_tools) to the numeric engine (core).

Shared by the CLI, the add-on and the evaluation.
"""
