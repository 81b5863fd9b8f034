"""Property groups: per object (the element's tags), per scene (inputs and results of the panels)."""

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from workface.core.detection.task_states import IMPLIED, OBSERVED, TASK_STATES
from workface.core.io.task_chart import STATE_LABELS

from . import model_session, photo_overlay, step_list, step_view, tagging, task_states_view

PLAN_SOURCES = (
    ("WORK_SCHEDULE", "Work schedule", "Steps from the IFC's IfcWorkSchedule (task outputs in sequence)"),
    ("MS_PROJECT", "MS Project", "Steps from an MS Project XML file and a CSV mapping its tasks to elements"),
    ("GEOMETRY", "Geometry", "Steps from the geometry: bottom-up courses, supports before what they carry"),
)

RIG_PRESETS = (
    ("group4", "Group of 4", "The paper's 4-camera group facing the largest wall face"),
    ("around8", "Around 8", "8 cameras at 45 degree intervals"),
    ("tripod12", "Tripod 12", "The paper's 12-image tripod pattern"),
)

MODEL_VIEWS = (
    (photo_overlay.SOLID, "Solid", "The model hides the photo behind it"),
    (photo_overlay.WIREFRAME, "Wire", "Only the model's edges over the photo"),
    (photo_overlay.SEE_THROUGH, "X-ray", "The model semi-transparent over the photo"),
)

RENDER_PRESETS = (
    ("test", "Test (640 x 480)", "Small and quick, same field of view as sim-2048"),
    ("sim-2048", "sim-2048", "The paper's simulated camera: 2048 x 1536, f = 1525.1 px"),
    ("sim-1024", "sim-1024", "The paper's simulated camera halved: 1024 x 768, f = 762.55 px"),
    ("zed2i", "ZED 2i", "The paper's physical camera: 2208 x 1242, f = 1063.6 px"),
)

# Numbered by bits: the Tasks list's state filter takes these items as a set (ENUM_FLAG).
TASK_STATE_ITEMS = tuple((state, STATE_LABELS[state].capitalize(), f"The task is {STATE_LABELS[state]}",
                          task_states_view.STATE_ICONS[state], 1 << index)
                         for index, state in enumerate(TASK_STATES))
EVIDENCE_ITEMS = (
    (OBSERVED, "Observed", "The task's own elements show its state"),
    (IMPLIED, "Implied", "Precedence gives the state: a later task is complete or started"),
)

#: The material menu's one item while the IFC has no materials.
NO_MATERIAL = "NONE"
# Blender keeps only a pointer to the strings of dynamic enum items: the list must outlive the call.
_material_items: list[tuple[str, str, str]] = []


def _ifc_material_items(self, context):
    names = tagging.material_names(model_session.current(), context.scene)
    _material_items[:] = [(name, name, f"IFC material {name}") for name in names] or [
        (NO_MATERIAL, "(none yet)", "The IFC has no materials yet: type a new name")
    ]
    return _material_items


def _select_active_step(self, context):
    step_list.select_active_step(model_session.current(), context.scene, context.view_layer)


def _select_active_task(self, context):
    task = task_states_view.active_task(self)
    if task is not None:
        task_states_view.select_task_elements(model_session.current(), context.scene, context.view_layer, task.id)


def _update_model_view(self, context):
    photo_overlay.show_model_as(self.model_view)


def _update_photo_in_front(self, context):
    photo_overlay.put_photos_in_front(context.scene, self.photo_in_front)


def _update_built_through(self, context):
    step = self.built_through if self.use_built_through else None
    step_view.show_built_through(model_session.current(), context.scene, step)


class WorkfaceObjectProperties(bpy.types.PropertyGroup):
    """The Workface tags of one element object; the IFC follows these (also after undo)."""

    global_id: StringProperty(name="GlobalId", description="GlobalId of the IFC element this object stands for")
    ifc_class: StringProperty(name="IFC class")
    step: IntProperty(name="Step", description="Plan step that places this element; 0 = untagged", min=0)
    material: StringProperty(name="Material", description="Name of the element's IfcMaterial")
    probability: FloatProperty(
        name="Probability", description="Detected P(observed) at the evaluated step; negative = not visible",
        default=-1.0,
    )
    detected: BoolProperty(name="Detected")
    evaluated_step: IntProperty(name="Evaluated step", description="Plan step whose probability is shown; 0 = none")
    task_id: StringProperty(name="Task", description="Id of the task that builds this element; empty = no task")
    out_of_sequence: BoolProperty(
        name="Out of sequence", description="Detected while a predecessor of its task is not far enough",
    )


class WorkfaceStepProperties(bpy.types.PropertyGroup):
    """One row of the Plan panel's step list (``name`` is what its filter matches: the step and materials)."""

    step: IntProperty(name="Step")
    count: IntProperty(name="Elements")
    materials: StringProperty(name="Materials", description="The step's materials with their counts")
    task_name: StringProperty(name="Task", description="The schedule's task that builds the step; empty = none")
    start: StringProperty(name="Start", description="Scheduled start of the step's task (ISO date)")
    finish: StringProperty(name="Finish", description="Scheduled finish of the step's task (ISO date)")


class WorkfaceLegendProperties(bpy.types.PropertyGroup):
    """One row of the colour legend: what the colour means (``name``) and the colour itself."""

    color: FloatVectorProperty(name="Colour", subtype="COLOR", size=4, min=0.0, max=1.0)


class WorkfaceDeliveryItem(bpy.types.PropertyGroup):
    """One line of the delivery list: a material and how many elements of it the next step needs."""

    material: StringProperty()
    count: IntProperty()
    global_ids: StringProperty(description="GlobalIds of the elements to deliver, separated by spaces")


class WorkfaceTaskProperties(bpy.types.PropertyGroup):
    """One task of the last detection's task graph and its detected state (``name`` is the task's name)."""

    id: StringProperty(name="Id", description="IfcTask GlobalId, or step-K for step K of a plan without schedule")
    identification: StringProperty(name="Identification", description="What the planner calls the task")
    state: EnumProperty(name="State", items=TASK_STATE_ITEMS)
    evidence: EnumProperty(name="Evidence", items=EVIDENCE_ITEMS)
    built_fraction: FloatProperty(
        name="Built", subtype="FACTOR", min=0.0, max=1.0, description="Detected share of the visible elements",
    )
    element_count: IntProperty(name="Elements")
    frontier: BoolProperty(name="Frontier", description="Not complete, and its predecessors let the crews go on")
    start: StringProperty(name="Start", description="Scheduled start (ISO date); empty = none")
    finish: StringProperty(name="Finish", description="Scheduled finish (ISO date); empty = none")


class WorkfaceCheckProperties(bpy.types.PropertyGroup):
    """One specification of the last model check (``name`` is the specification's) and the elements failing it."""

    applicable: IntProperty(name="Elements", description="How many elements the specification applies to")
    failure_count: IntProperty(name="Failing", description="How many of them fail it")
    global_ids: StringProperty(description="GlobalIds of the failing elements, separated by spaces")
    reason: StringProperty(name="Why", description="ifctester's reason for the first failure")
    instructions: StringProperty(name="Fix", description="What the specification asks the modeller to do")


class WorkfaceDetectionProperties(bpy.types.PropertyGroup):
    """The method's parameters, with the paper's defaults."""

    voxel_size: FloatProperty(
        name="Voxel size (δ)", default=0.0254, min=0.001, soft_max=0.2, precision=4, unit="LENGTH",
        description="Voxel width; the paper used 1 inch",
    )
    density: FloatProperty(
        name="Density (ρ)", default=15500.0, min=100.0, soft_max=100000.0,
        description="As-planned surface sampling density in points per m²",
    )
    threshold: FloatProperty(
        name="Threshold", default=0.25, min=0.0, max=1.0,
        description="An element counts as built when occupied / (occupied + empty) exceeds this",
    )
    max_distance: FloatProperty(
        name="Distance", default=4.0, min=0.1, soft_max=50.0, unit="LENGTH",
        description="Voxels farther than this from a camera count as blocked for that image",
    )
    distance_from_cameras: BoolProperty(
        name="Farther for far cameras", default=True,
        description="Take the distance as the least: cameras that stand farther from the model (a drone, a "
                    "scanner) get a limit that reaches what they see, and the report says so",
    )
    occlusion_aware: BoolProperty(
        name="Occlusion-aware",
        description="Beyond the paper: pixels hidden by unplanned objects in the cloud block the voxels behind them, "
                    "and a voxel needs two unblocked views",
    )
    nearest_surface: BoolProperty(
        name="Nearest surface",
        description="Beyond the paper: an as-built point counts only for the placed element whose planned surface is "
                    "nearest to it, so a built unit's edge does not make the unbuilt unit above it look occupied",
    )
    write_bcf: BoolProperty(
        name="Write BCF",
        description="Also write progress.bcf into the report folder: the elements built out of sequence as BCF "
                    "topics, each with a view from the nearest photo",
    )


class WorkfaceSceneProperties(bpy.types.PropertyGroup):
    ifc_path: StringProperty(name="IFC file", subtype="FILE_PATH")
    model_checked: BoolProperty(description="The model was checked since it was opened")
    model_check: CollectionProperty(type=WorkfaceCheckProperties)
    model_check_tags: StringProperty(description="Digest of the element tags the last check saw")

    material_choice: EnumProperty(name="Material", items=_ifc_material_items, description="A material of the IFC")
    new_material: StringProperty(
        name="New material", description="Name of a material to add (leave empty to use the chosen one)"
    )
    step_value: IntProperty(name="Step", default=1, min=1)
    use_next_step: BoolProperty(name="Next step", description="Tag with the step after the highest step in use")

    steps: CollectionProperty(type=WorkfaceStepProperties)
    active_step_index: IntProperty(name="Step", update=_select_active_step)
    untagged_count: IntProperty(name="Untagged")

    color_mode: StringProperty(name="Colours", description="What the element colours show (legend.TITLES)")
    legend: CollectionProperty(type=WorkfaceLegendProperties)

    use_built_through: BoolProperty(name="Show built through step", update=_update_built_through)
    built_through: IntProperty(name="Built through", min=0, default=0, update=_update_built_through)

    plan_source: EnumProperty(name="Source", items=PLAN_SOURCES, default="GEOMETRY")
    msproject_path: StringProperty(name="MS Project XML", subtype="FILE_PATH")
    msproject_map_path: StringProperty(
        name="Task mapping", subtype="FILE_PATH",
        description="CSV with a GlobalId column and a task UID or task name column",
    )

    photos_dir: StringProperty(name="Photos", subtype="DIR_PATH")
    cameras_path: StringProperty(
        name="Cameras", subtype="FILE_PATH",
        description="COLMAP model folder or Workface cameras JSON; empty = look in the photos folder",
    )
    model_view: EnumProperty(name="Model", items=MODEL_VIEWS, default=photo_overlay.SOLID,
                             update=_update_model_view, description="How the model shows over the photos")
    photo_in_front: BoolProperty(name="Photo in front", update=_update_photo_in_front,
                                 description="Draw the photos in front of the model in the camera views")
    simulate_step: IntProperty(name="Built through", min=0, default=1)
    rig_preset: EnumProperty(name="Rig", items=RIG_PRESETS, default="group4")
    render_preset: EnumProperty(name="Camera", items=RENDER_PRESETS, default="test")
    use_selected_cameras: BoolProperty(
        name="From selected cameras", description="Render from the selected camera objects instead of a rig"
    )
    simulate_dir: StringProperty(name="Output", subtype="DIR_PATH")

    detection: PointerProperty(type=WorkfaceDetectionProperties)
    report_dir: StringProperty(name="Report folder", subtype="DIR_PATH")
    stage: StringProperty(name="Stage")
    stage_kind: StringProperty(name="Job", description="Which job the stage is of (background_job.DETECT, RENDER)")
    has_result: BoolProperty()
    current_step: IntProperty(name="Current step")
    step_count: IntProperty(name="Steps in plan")
    deliveries: CollectionProperty(type=WorkfaceDeliveryItem)
    look_ahead: IntProperty(name="Look ahead", default=3, min=1, soft_max=20,
                            description="How many steps from the current one the Results panel lists")
    board_image: StringProperty(name="Progress board image")
    bcf_path: StringProperty(name="BCF", description="The last detection's progress.bcf; empty = none written")
    bcf_topic_count: IntProperty(name="BCF topics")
    tasks: CollectionProperty(type=WorkfaceTaskProperties)
    active_task_index: IntProperty(name="Task", update=_select_active_task)
    task_graph_source: StringProperty(
        name="Task graph", description="Where the tasks came from: schedule (the IFC's work schedule) or steps",
    )
    out_of_sequence_count: IntProperty(name="Out of sequence")
    capture_date: StringProperty(name="Captured", description="Date the photos were taken, YYYY-MM-DD; "
                                 "empty = today. Tasks are behind, on time or ahead of their dates on it")


CLASSES = (
    WorkfaceObjectProperties,
    WorkfaceStepProperties,
    WorkfaceLegendProperties,
    WorkfaceDeliveryItem,
    WorkfaceTaskProperties,
    WorkfaceCheckProperties,
    WorkfaceDetectionProperties,
    WorkfaceSceneProperties,
)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Object.workface = PointerProperty(type=WorkfaceObjectProperties)
    bpy.types.Scene.workface = PointerProperty(type=WorkfaceSceneProperties)


def unregister():
    del bpy.types.Scene.workface
    del bpy.types.Object.workface
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
