"""What a simulated site contains in an as-built state, as plain arrays handed to the render workers.

The state is the set of built elements' GlobalIds (:func:`site_built_ids` makes it from a plan
step or from ids); the elements of the plan are those tagged with a step and with geometry.

The parent process reads the IFC once and writes a :class:`SceneSpec` (the visible elements'
meshes with their materials and object-index numbers, the ground, props, occluders and the
lighting) to one ``.npz`` file; each render worker rebuilds the Blender scene from it.

Object indices (Blender's ``pass_index``, the ``IndexOB`` pass): model elements are 1..E in
:attr:`SceneSpec.objects` order, occluders start at :data:`OCCLUDER_INDEX_BASE`, the ground and
props are 0 like the sky.
"""

import json
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workface.addon.simulator.lighting import Lighting
from workface.addon.simulator.props import SiteObject, ground, site_props
from workface.core.as_built import as_built_ids

OCCLUDER_INDEX_BASE = 30000
#: Largest dimension (m) below which an element is one masonry unit rather than a wall.
UNIT_SIZE_LIMIT = 0.6


@dataclass(frozen=True)
class SceneObject:
    """One mesh of the scene.

    Attributes
    ----------
    name, material : str
    vertices : (n, 3) float64, world
    faces : (m, 3) int64
    pass_index : int
        Value in the object-index pass (0: not tracked).
    global_id : str or None
        IFC GlobalId for model elements.
    """

    name: str
    material: str
    vertices: np.ndarray
    faces: np.ndarray
    pass_index: int = 0
    global_id: str | None = None


@dataclass(frozen=True)
class SceneSpec:
    objects: tuple[SceneObject, ...]
    lighting: Lighting

    def index_table(self) -> dict[int, dict]:
        """Object index -> ``{"kind": "element"|"occluder", "name", "global_id"}`` for tracked objects."""
        return {
            obj.pass_index: {"kind": "element" if obj.global_id is not None else "occluder",
                             "name": obj.name, "global_id": obj.global_id}
            for obj in self.objects if obj.pass_index > 0
        }


def element_material(material: str | None, ifc_class: str, bbox: np.ndarray) -> str:
    """The site material (see :mod:`workface.addon.simulator.materials`) an IFC element is rendered with.

    Masonry is recognised from the material name; elements smaller than a unit module get
    the per-unit material, larger ones the running-bond wall.
    """
    text = f"{material or ''} {ifc_class}".lower()
    extent = np.asarray(bbox, float)[1] - np.asarray(bbox, float)[0]
    size = "unit" if float(np.max(extent)) < UNIT_SIZE_LIMIT else "wall"
    if "brick" in text:
        return f"brick_{size}"
    if any(word in text for word in ("cmu", "block", "masonry", "ytong", "xella")):
        return f"cmu_{size}"
    return "concrete"


def plan_elements(elements: Sequence) -> list:
    """The elements of the plan, in model order: tagged with a plan step and with geometry.

    Untagged elements are not part of the plan and are never built.
    """
    return [element for element in elements if element.has_geometry and element.step is not None]


def site_built_ids(elements: Sequence, built_through: int | None = None,
                   built_ids: Iterable[str] | None = None) -> frozenset[str]:
    """The GlobalIds of the built elements: those placed at steps ``<= built_through``, or ``built_ids``.

    Exactly one of the two is given; ids of ``built_ids`` outside :func:`plan_elements` are refused.
    """
    plan = plan_elements(elements)
    return as_built_ids([element.global_id for element in plan], [element.step for element in plan],
                        built_through, built_ids)


def visible_elements(elements: Sequence, built: Collection[str]) -> list:
    """The elements of the plan whose GlobalIds are in ``built``, in model order."""
    return [element for element in plan_elements(elements) if element.global_id in built]


def build_scene_spec(elements: Sequence, model_bbox: np.ndarray, built: Collection[str], lighting: Lighting,
                     occluders: Sequence[SiteObject] = ()) -> SceneSpec:
    """The scene of the model in the as-built state ``built``.

    Parameters
    ----------
    elements : sequence of workface.ifc_tools.elements.Element
    model_bbox : (2, 3) float64
        Bounds of the whole model, which place the ground and props whatever is built.
    built : collection of str
        GlobalIds of the built elements (:func:`site_built_ids`); the others are not shown.
    lighting : Lighting
    occluders : sequence of SiteObject
    """
    objects = [
        SceneObject(f"element_{i:05d}", element_material(e.material, e.ifc_class, e.bbox),
                    e.vertices, e.faces, pass_index=i + 1, global_id=e.global_id)
        for i, e in enumerate(visible_elements(elements, built))
    ]
    objects += [SceneObject(o.name, o.material, o.vertices, o.faces, pass_index=OCCLUDER_INDEX_BASE + i)
                for i, o in enumerate(occluders)]
    dressing = (ground(model_bbox), *site_props(model_bbox))
    objects += [SceneObject(o.name, o.material, o.vertices, o.faces) for o in dressing]
    return SceneSpec(tuple(objects), lighting)


def save_scene_spec(spec: SceneSpec, path: Path) -> Path:
    """Write ``spec`` as one ``.npz`` (meshes plus a JSON header)."""
    arrays = {}
    header = {"lighting": spec.lighting.to_json(), "objects": []}
    for i, obj in enumerate(spec.objects):
        arrays[f"v{i}"] = np.asarray(obj.vertices, np.float64)
        arrays[f"f{i}"] = np.asarray(obj.faces, np.int64)
        header["objects"].append({"name": obj.name, "material": obj.material, "pass_index": obj.pass_index,
                                  "global_id": obj.global_id})
    np.savez(path, header=np.array(json.dumps(header)), **arrays)
    return Path(path)


def load_scene_spec(path: Path) -> SceneSpec:
    """Read a :func:`save_scene_spec` file."""
    with np.load(path) as data:
        header = json.loads(str(data["header"]))
        objects = tuple(SceneObject(entry["name"], entry["material"], data[f"v{i}"], data[f"f{i}"],
                                    entry["pass_index"], entry["global_id"])
                        for i, entry in enumerate(header["objects"]))
    light = header["lighting"]
    sun = None if light["sun_direction"] is None else np.array(light["sun_direction"])
    lighting = Lighting(light["name"], sun, light["sun_strength"], tuple(light["sun_color"]),
                        tuple(light["sky_color"]), light["sky_strength"])
    return SceneSpec(objects, lighting)
