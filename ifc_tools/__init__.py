"""Everything IFC: reading elements, tagging them with material and plan step, plans and schedules."""
