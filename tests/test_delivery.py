"""What to deliver: the current step's elements grouped by material, with their workface locations."""

import numpy as np

from workface.core.detection.delivery import plan_delivery
from workface.core.planned import PlannedElement

UNIT_BOX = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
FACES = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])


def block(element_id: str, step: int, material: str, offset=(0.0, 0.0, 0.0), zone: str = "") -> PlannedElement:
    return PlannedElement(id=element_id, name=f"{material} {element_id}", material=material, step=step,
                          vertices=UNIT_BOX * [0.4, 0.2, 0.2] + offset, faces=FACES, location=zone)


PLAN = [block("b1", 1, "brick"), block("c1", 2, "CMU 8x8x16", (1, 0, 0), "Level 1"),
        block("b2", 2, "brick", (2, 0, 0), "Level 1"), block("c2", 2, "CMU 8x8x16", (3, 0, 0)),
        block("m1", 3, "mortar", (0, 0, 1))]


def test_the_current_steps_elements_are_grouped_by_material_with_counts():
    delivery = plan_delivery(PLAN, current_step=2, n_steps=3)
    assert [(material.material, material.count) for material in delivery.materials] == [
        ("CMU 8x8x16", 2), ("brick", 1)]
    assert [element.id for element in delivery.materials[0].elements] == ["c1", "c2"]
    assert delivery.count == 3 and not delivery.complete


def test_each_element_carries_its_centroid_and_zone():
    entry = plan_delivery(PLAN, 2, 3).to_list()[0]
    assert entry["material"] == "CMU 8x8x16" and entry["count"] == 2
    assert entry["elements"][0] == {"id": "c1", "name": "CMU 8x8x16 c1",
                                    "location": {"centroid": [1.2, 0.1, 0.1], "zone": "Level 1"}}
    assert entry["elements"][1]["location"]["zone"] is None


def test_past_the_last_step_construction_is_complete_and_nothing_is_delivered():
    delivery = plan_delivery(PLAN, current_step=4, n_steps=3)
    assert delivery.complete and delivery.materials == () and delivery.to_list() == []
    assert delivery.summary().startswith("Construction complete")


def test_the_summary_names_counts_materials_and_zones():
    summary = plan_delivery(PLAN, 2, 3).summary()
    assert summary.splitlines() == ["Deliver for step 2 of 3 (3 elements):",
                                    "  2 x CMU 8x8x16 to Level 1", "  1 x brick to Level 1"]
