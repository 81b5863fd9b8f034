"""Jobs: the steps that tie IFC reading (ifc_tools) to the numeric engine (core), shared by the CLI, the add-on and the evaluation."""
