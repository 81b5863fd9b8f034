"""The sample masonry models: sizes of the paper's experiments, sound geometry, a buildable plan, valid IFC."""

import subprocess
import sys
from collections import Counter, defaultdict
from dataclasses import dataclass

import ifcopenshell
import ifcopenshell.util.element
import ifcopenshell.validate
import manifold3d
import numpy as np
import pytest
import rtree
import trimesh

from workface.cli import main
from workface.ifc_tools.elements import load_elements
from workface.ifc_tools.tags import get_step
from workface.sample_models import SAMPLE_FILES
from workface.sample_models.bond import straight_wall
from workface.sample_models.generate import generate_sample, sample_units
from workface.sample_models.units import BRICK, CMU, HALF_BRICK, HALF_CMU, MORTAR_JOINT, UNITS, unit_mesh

OVERLAP_LIMIT = 1e-6  # 1 cm^3 in m^3
CONTACT_AREA = 1e-4  # 1 cm^2: the least footprint overlap that counts as bearing on a unit below
LEVEL_TOLERANCE = 1e-4


@pytest.fixture(scope="module")
def foundation():
    return load_elements(SAMPLE_FILES["foundation"])


@pytest.fixture(scope="module")
def cmu_corner():
    return load_elements(SAMPLE_FILES["cmu-corner"])


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    path = tmp_path_factory.mktemp("site") / "site.ifc"
    assert main(["sample", "site", "--elements", "500", "--seed", "3", "-o", str(path)]) == 0
    return load_elements(path)


def overlapping_pairs(elements, limit=OVERLAP_LIMIT):
    """Pairs of element names whose meshes intersect by at least ``limit`` m^3.

    Candidates are the pairs whose bounding boxes, grown by a joint, touch in an R-tree, so
    neighbours across every mortar joint are checked exactly with manifold3d.
    """
    index = rtree.index.Index(interleaved=True, properties=rtree.index.Property(dimension=3))
    for number, element in enumerate(elements):
        index.insert(number, np.concatenate(element.bbox + [[-MORTAR_JOINT] * 3, [MORTAR_JOINT] * 3]).tolist())
    solids = [manifold3d.Manifold(manifold3d.Mesh(e.vertices.astype(np.float32), e.faces.astype(np.uint32)))
              for e in elements]
    overlapping = []
    for number, element in enumerate(elements):
        for other in index.intersection(element.bbox.reshape(-1).tolist()):
            if other > number and (solids[number] ^ solids[other]).volume() >= limit:
                overlapping.append((element.name, elements[other].name))
    return overlapping


def unsupported_units(elements):
    """Names of units that neither stand on z = 0 nor bear on a unit of an earlier step one bed joint below."""
    unsupported = []
    for element in elements:
        bottom = element.bbox[0, 2]
        if abs(bottom) < LEVEL_TOLERANCE:
            continue
        supported = False
        for other in elements:
            if other.step >= element.step:
                continue
            gap = bottom - other.bbox[1, 2]
            if abs(gap - MORTAR_JOINT) > LEVEL_TOLERANCE:
                continue
            overlap = (np.minimum(element.bbox[1, :2], other.bbox[1, :2])
                       - np.maximum(element.bbox[0, :2], other.bbox[0, :2]))
            if np.all(overlap > 0) and overlap.prod() >= CONTACT_AREA:
                supported = True
                break
        if not supported:
            unsupported.append(element.name)
    return unsupported


def test_foundation_has_447_units_in_57_steps(foundation):
    assert len(foundation) == 447
    assert sorted({element.step for element in foundation}) == list(range(1, 58))
    assert Counter(element.material for element in foundation) == {"CMU": 42, "Standard brick": 405}


def test_foundation_brick_steps_deliver_seven_or_eight_bricks(foundation):
    bricks_per_step = Counter(element.step for element in foundation if element.material == "Standard brick")
    assert set(bricks_per_step.values()) == {7, 8}
    assert {bricks_per_step[19], bricks_per_step[23]} == {7, 8}


def test_foundation_plan_follows_wall_face_and_course(foundation):
    face_course_by_step = defaultdict(set)
    for element in foundation:
        label, position = element.name.split(" ")
        face, course, _ = position.split("-")
        face_course_by_step[element.step].add((label, course) if label == "CMU" else (label, face, course))
    assert all(len(keys) == 1 for keys in face_course_by_step.values())


def test_cmu_corner_has_10_cmus_one_per_step(cmu_corner):
    assert len(cmu_corner) == 10
    assert sorted(element.step for element in cmu_corner) == list(range(1, 11))
    assert {element.material for element in cmu_corner} == {"CMU"}


@pytest.mark.slow
def test_site_has_the_requested_number_of_units_and_consecutive_steps(site):
    steps = sorted({element.step for element in site})
    assert len(site) == 500
    assert steps == list(range(1, len(steps) + 1))
    assert len({element.global_id for element in site}) == 500


def test_models_stand_on_the_ground_near_the_origin(foundation, cmu_corner):
    for elements in (foundation, cmu_corner):
        assert elements.bbox[0] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
        assert np.all(elements.bbox[1] < 2.0)


@pytest.mark.parametrize("model", ["foundation", "cmu_corner", "site"])
@pytest.mark.slow
def test_no_two_units_overlap(model, request):
    assert overlapping_pairs(request.getfixturevalue(model)) == []


def test_overlap_check_finds_a_unit_pushed_into_its_neighbour(cmu_corner):
    first, second = cmu_corner[0], cmu_corner[1]
    pushed = type(second)(**{**second.__dict__, "vertices": second.vertices - [0.02, 0.0, 0.0]})
    assert overlapping_pairs([first, pushed]) == [(first.name, second.name)]


@pytest.mark.parametrize("model", ["foundation", "cmu_corner", "site"])
@pytest.mark.slow
def test_every_unit_rests_on_the_ground_or_on_units_of_earlier_steps(model, request):
    assert unsupported_units(request.getfixturevalue(model)) == []


def test_support_check_rejects_the_plan_built_top_down(cmu_corner):
    reversed_plan = [type(e)(**{**e.__dict__, "step": 11 - e.step}) for e in cmu_corner]
    assert len(unsupported_units(reversed_plan)) == 5


def test_unit_meshes_are_watertight_and_cmus_keep_their_cores():
    for unit in UNITS.values():
        mesh = trimesh.Trimesh(*unit_mesh(unit), process=False)
        assert mesh.is_watertight and mesh.is_winding_consistent
        assert mesh.volume == pytest.approx(unit.analytic_volume, rel=0.02)
    box = np.prod(CMU.size)
    assert CMU.analytic_volume < 0.7 * box
    assert len(CMU.cores) == 2 and len(HALF_CMU.cores) == 1


def test_cmus_in_the_file_are_watertight_with_the_core_volume_removed(foundation):
    cmus = [element for element in foundation if element.material == "CMU"]
    for element in cmus:
        mesh = trimesh.Trimesh(element.vertices, element.faces)
        assert mesh.is_watertight
        assert mesh.volume == pytest.approx(CMU.analytic_volume, rel=0.02)


def test_running_bond_wall_has_half_units_at_the_ends_of_every_other_course():
    courses = straight_wall(BRICK, HALF_BRICK, (0.0, 0.0), "x", modules=6, courses=3)
    assert [[placement.unit for placement in course] for course in courses] == [
        [BRICK] * 6,
        [HALF_BRICK] + [BRICK] * 5 + [HALF_BRICK],
        [BRICK] * 6,
    ]
    assert courses[1][-1].bounds[1, 0] == pytest.approx(courses[0][-1].bounds[1, 0])
    head_joint_centre = courses[1][0].bounds[1, 0] + MORTAR_JOINT / 2
    assert head_joint_centre == pytest.approx(courses[0][0].bounds[:, 0].mean())


def test_stack_bond_repeats_the_first_course():
    courses = straight_wall(CMU, HALF_CMU, (0.0, 0.0), "y", modules=4, courses=2, bond="stack")
    assert [p.bounds[:, :2].tolist() for p in courses[0]] == [p.bounds[:, :2].tolist() for p in courses[1]]


def schedule_steps(model: ifcopenshell.file) -> tuple[dict[str, int], list[tuple[int, int, str]]]:
    """GlobalId -> step of the task that outputs it, and (step, next step, sequence type) links."""
    task_step = {task.id(): int(task.Identification) for task in model.by_type("IfcTask")}
    outputs = {}
    for relation in model.by_type("IfcRelAssignsToProduct"):
        for task in relation.RelatedObjects:
            if task.is_a("IfcTask"):
                outputs[relation.RelatingProduct.GlobalId] = task_step[task.id()]
    links = sorted(
        (task_step[rel.RelatingProcess.id()], task_step[rel.RelatedProcess.id()], rel.SequenceType)
        for rel in model.by_type("IfcRelSequence")
    )
    return outputs, links


@pytest.mark.parametrize("kind", ["foundation", "cmu-corner"])
def test_work_schedule_agrees_with_the_plan_steps(kind):
    model = ifcopenshell.open(str(SAMPLE_FILES[kind]))
    outputs, links = schedule_steps(model)
    units = model.by_type("IfcBuildingElementPart")
    assert outputs == {unit.GlobalId: get_step(unit) for unit in units}
    last = max(outputs.values())
    assert links == [(step, step + 1, "FINISH_START") for step in range(1, last)]
    assert len(model.by_type("IfcWorkSchedule")) == 1


@pytest.mark.parametrize("kind", ["foundation", "cmu-corner"])
def test_units_share_type_geometry_through_mapped_items_and_carry_styled_materials(kind):
    model = ifcopenshell.open(str(SAMPLE_FILES[kind]))
    for unit in model.by_type("IfcBuildingElementPart"):
        (representation,) = unit.Representation.Representations
        (item,) = representation.Items
        unit_type = ifcopenshell.util.element.get_type(unit)
        assert item.is_a("IfcMappedItem") and item.MappingSource in unit_type.RepresentationMaps
        assert (unit_type.PredefinedType == "USERDEFINED"
                and unit_type.ElementType == unit.ObjectType in ("Brick", "CMU"))
    face_sets = model.by_type("IfcPolygonalFaceSet")
    assert len(face_sets) == len(model.by_type("IfcBuildingElementPartType"))
    categories = {material.Name: material.Category for material in model.by_type("IfcMaterial")}
    assert set(categories.items()) <= {("Standard brick", "brick"), ("CMU", "block")}
    for material in model.by_type("IfcMaterial"):
        (definition,) = material.HasRepresentation
        styles = [style for rep in definition.Representations for item in rep.Items for style in item.Styles]
        colour = styles[0].Styles[0].SurfaceColour
        red_over_blue = colour.Red / colour.Blue
        assert red_over_blue > 2 if material.Category == "brick" else red_over_blue == pytest.approx(1, abs=0.1)


@pytest.mark.parametrize("kind", ["foundation", "cmu-corner"])
@pytest.mark.slow
def test_regeneration_reproduces_the_committed_file(kind, tmp_path):
    # A fresh process, as a user runs it: entity numbering in ifcopenshell.api depends on
    # what else the process has opened before.
    regenerated = tmp_path / SAMPLE_FILES[kind].name
    subprocess.run([sys.executable, "-m", "workface", "sample", kind, "-o", str(regenerated)],
                   check=True, capture_output=True)
    committed = ifcopenshell.open(str(SAMPLE_FILES[kind]))
    ids = {unit.Name: unit.GlobalId for unit in ifcopenshell.open(str(regenerated)).by_type("IfcBuildingElementPart")}
    assert ids == {unit.Name: unit.GlobalId for unit in committed.by_type("IfcBuildingElementPart")}, (
        f"regenerate with: workface sample {kind} -o {SAMPLE_FILES[kind].name}"
    )
    assert regenerated.read_bytes() == SAMPLE_FILES[kind].read_bytes(), (
        f"regenerate with: workface sample {kind} -o {SAMPLE_FILES[kind].name}"
    )


def test_global_ids_follow_the_seed():
    default = {unit.Name: unit.GlobalId for unit in generate_sample("cmu-corner").by_type("IfcBuildingElementPart")}
    seeded = {unit.Name: unit.GlobalId
              for unit in generate_sample("cmu-corner", seed=7).by_type("IfcBuildingElementPart")}
    assert default.keys() == seeded.keys()
    assert not set(default.values()) & set(seeded.values())


@pytest.mark.parametrize("kind", ["foundation", "cmu-corner"])
@pytest.mark.slow
def test_committed_files_pass_ifcopenshell_validate(kind):
    logger = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(ifcopenshell.open(str(SAMPLE_FILES[kind])), logger, express_rules=True)
    assert logger.statements == []


@pytest.mark.slow
def test_site_file_passes_ifcopenshell_validate(tmp_path):
    path = tmp_path / "site.ifc"
    assert main(["sample", "site", "--elements", "120", "-o", str(path)]) == 0
    logger = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(ifcopenshell.open(str(path)), logger, express_rules=True)
    assert logger.statements == []


@pytest.mark.parametrize(
    "argv, message",
    [
        (["sample", "site", "--elements", "0"], "--elements must be between"),
        (["sample", "foundation", "--elements", "5"], "only applies to the site sample"),
    ],
)
def test_bad_sample_arguments_are_one_line_errors(argv, message, tmp_path, capsys):
    assert main(argv + ["-o", str(tmp_path / "x.ifc")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.ifc").exists()


@dataclass(frozen=True)
class LaidUnit:
    """A unit straight from the layout, with the fields the geometry checks read from IFC elements."""

    name: str
    step: int
    bbox: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray


def laid_units(placements) -> list[LaidUnit]:
    units = []
    for placement in placements:
        vertices, faces = unit_mesh(placement.unit)
        world = vertices @ placement.world_from_unit[:3, :3].T + placement.world_from_unit[:3, 3]
        units.append(LaidUnit(placement.name, placement.step, placement.bounds, world, faces))
    return units


def test_stack_bond_foundation_has_no_overlaps_and_a_buildable_plan():
    elements = laid_units(sample_units("foundation", bond="stack"))
    assert len(elements) == 447
    assert overlapping_pairs(elements) == []
    assert unsupported_units(elements) == []
