"""Detected progress as BCF issues (``progress.bcf``) that coordinators open beside the model.

Topics, in plan order of their tasks:

- **Out of sequence**: one per task with elements built while its predecessors are not far enough
  (a finish-to-start predecessor not complete, a start-to-start one not started); its elements are
  the task's out-of-sequence ones, and the description names the predecessors that hold it back.
- **Behind schedule**, given a capture date and tasks with scheduled dates: one per task due to finish
  before the capture day and not complete, or due to start before it and not started. Its elements
  are all the task's elements. A task no camera saw is not judged: the capture cannot tell.

Each topic has one viewpoint that selects (and colours) its elements by GlobalId and looks at them
from the nearest capture camera that frames them (:func:`workface.core.io.snapshot_images.snapshot_view`),
and that view's snapshot. The camera is in the model's own frame, which is what BCF expects: IFC
world coordinates in metres, Z up, ``CameraDirection`` the optical axis, ``CameraUpVector`` the image's
up; ``FieldOfView`` is the camera's vertical field of view (how BCF 3.0 defines it and Solibri reads
it; a reader taking it as horizontal shows a wider view on a landscape screen, the elements still in it).

The file is BCF 2.1, written with bcf-client: BIMcollab, Solibri and Bonsai's BCF panel all read 2.1,
while 3.0 is not read by every version of these still in use. A topic's one viewpoint has the file
names BCF 1.0 fixed and 2.1 keeps for the first viewpoint, ``viewpoint.bcfv`` and ``snapshot.png``. A capture
without issues still gives a BCF, with no topics: a reader can tell "checked, nothing found" from
"not checked", and the report names the same file every time.
"""

import datetime
import os
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workface.core.cameras.camera import Camera
from workface.core.detection.task_states import COMPLETE, IN_PROGRESS, NOT_STARTED, NOT_VISIBLE, TaskStates
from workface.core.io.atomic_files import staged_path
from workface.core.io.snapshot_images import SnapshotPainter, SnapshotView, snapshot_view, vertical_field_of_view
from workface.core.planned import PlannedElement
from workface.core.planning.task_plan import FINISH_START_TYPES, START_START, TaskPlan
from workface.core.progress import ProgressCallback, report
from workface.errors import listing

OUT_OF_SEQUENCE, BEHIND_SCHEDULE = "Out of sequence", "Behind schedule"
AUTHOR = "Workface"
TOPIC_STATUS = "Open"
#: Highlight colours (RGB) of each kind of topic, in the snapshot and in the viewpoint's colouring.
TOPIC_COLORS = {OUT_OF_SEQUENCE: (230, 0, 200), BEHIND_SCHEDULE: (230, 40, 0)}
VIEWPOINT_NAME, SNAPSHOT_NAME = "viewpoint.bcfv", "snapshot.png"


@dataclass(frozen=True)
class ProgressTopic:
    """One issue of the capture.

    Attributes
    ----------
    kind : str
        :data:`OUT_OF_SEQUENCE` or :data:`BEHIND_SCHEDULE` (the BCF topic type).
    title, description : str
    task_id : str
        The task the topic is about.
    element_ids : tuple of str
        The GlobalIds the viewpoint selects.
    """

    kind: str
    title: str
    description: str
    task_id: str
    element_ids: tuple[str, ...]


@dataclass
class ProgressBcf:
    """The topics of a capture with their views and snapshots, ready to be written (:meth:`write`).

    Attributes
    ----------
    topics : list of ProgressTopic
    views : list of SnapshotView
        One per topic.
    snapshots : list of bytes
        One PNG per topic.
    project_name : str
    ifc_project_id : str or None
        The model's IfcProject GlobalId, by which readers match the topics to the model.
    model_file : str or None
        The model's file name.
    created : datetime.datetime
        When the topics were made (UTC).
    notes : list of str
        What the caller should warn about (photos that could not be drawn, topics left out).
    """

    topics: list[ProgressTopic]
    views: list[SnapshotView]
    snapshots: list[bytes]
    project_name: str
    ifc_project_id: str | None
    model_file: str | None
    created: datetime.datetime
    notes: list[str] = field(default_factory=list)

    def write(self, path: str | os.PathLike) -> Path:
        """Write the BCF 2.1 file to ``path`` atomically."""
        bcfxml = self._bcfxml()
        with staged_path(path) as temporary:
            bcfxml.save(temporary)
        return Path(path)

    def summary(self) -> dict:
        """The number of topics, and of each kind (``out_of_sequence``, ``behind_schedule``)."""
        return {"topics": len(self.topics),
                **{_key(kind): sum(1 for topic in self.topics if topic.kind == kind)
                   for kind in (OUT_OF_SEQUENCE, BEHIND_SCHEDULE)}}

    def _bcfxml(self):
        from bcf.v2.bcfxml import BcfXml

        bcfxml = BcfXml.create_new(self.project_name)
        for topic, view, snapshot in zip(self.topics, self.views, self.snapshots):
            self._add_topic(bcfxml, topic, view, snapshot)
        return bcfxml

    def _add_topic(self, bcfxml, topic: ProgressTopic, view: SnapshotView, snapshot: bytes) -> None:
        import bcf.v2.model as mdl
        from bcf.v2.visinfo import VisualizationInfoHandler
        from xsdata.models.datatype import XmlDateTime

        created = XmlDateTime.from_datetime(self.created)
        handler = bcfxml.add_topic(topic.title, topic.description, AUTHOR, topic_type=topic.kind,
                                   topic_status=TOPIC_STATUS)
        handler.topic.creation_date = created
        handler.topic.labels = [AUTHOR, topic.kind]
        if self.model_file or self.ifc_project_id:
            handler.markup.header = mdl.Header(file=[mdl.HeaderFile(
                filename=self.model_file, date=created, ifc_project=self.ifc_project_id, is_external=True)])
        visualization = viewpoint(view.camera, topic.element_ids, TOPIC_COLORS[topic.kind])
        handler.viewpoints[VIEWPOINT_NAME] = VisualizationInfoHandler(visualization, snapshot=snapshot)
        handler.markup.viewpoints.append(mdl.ViewPoint(viewpoint=VIEWPOINT_NAME, snapshot=SNAPSHOT_NAME,
                                                       guid=visualization.guid))


def viewpoint(camera: Camera, element_ids: Sequence[str], color: tuple[int, int, int]):
    """A BCF 2.1 ``VisualizationInfo``: ``camera``'s perspective view (model frame), the elements selected
    and coloured ``color`` (RGB 0-255), every other element visible, spaces and openings hidden."""
    import bcf.v2.model as mdl

    rotation = camera.cam_from_world.rotation
    components = [mdl.Component(ifc_guid=element_id) for element_id in element_ids]
    return mdl.VisualizationInfo(
        guid=str(uuid.uuid4()),
        components=mdl.Components(
            view_setup_hints=mdl.ViewSetupHints(spaces_visible=False, space_boundaries_visible=False,
                                                openings_visible=False),
            selection=mdl.ComponentSelection(component=components),
            visibility=mdl.ComponentVisibility(default_visibility=True),
            coloring=mdl.ComponentColoring(color=[mdl.ComponentColoringColor(
                color="".join(f"{channel:02X}" for channel in color), component=list(components))])),
        perspective_camera=mdl.PerspectiveCamera(
            camera_view_point=mdl.Point(**_xyz(camera.centre_world)),
            # COLMAP's camera looks down +Z with +Y down the image: the up vector is -Y.
            camera_direction=mdl.Direction(**_xyz(rotation[2])),
            camera_up_vector=mdl.Direction(**_xyz(-rotation[1])),
            field_of_view=vertical_field_of_view(camera)))


def progress_topics(plan: TaskPlan, states: TaskStates,
                    capture_date: datetime.date | None = None) -> list[ProgressTopic]:
    """The out-of-sequence topics, then (with ``capture_date``) the behind-schedule ones, in plan order."""
    topics = _out_of_sequence_topics(plan, states)
    if capture_date is not None:
        topics += _behind_schedule_topics(states, capture_date)
    return topics


def _out_of_sequence_topics(plan: TaskPlan, states: TaskStates) -> list[ProgressTopic]:
    task_of = plan.task_of_element()
    early: dict[str, list[str]] = {}
    for element_id in states.out_of_sequence:
        early.setdefault(task_of[element_id], []).append(element_id)
    state_of = {state.task.id: state.state for state in states.states}
    topics = []
    for task_id in (task_id for task_id in plan.order if task_id in early):
        task = plan.task(task_id)
        waiting = holding_back(plan, task_id, state_of)
        description = (f"{_share(len(early[task_id]), len(task.element_ids))} of {task.describe()} "
                       f"{'is' if len(early[task_id]) == 1 else 'are'} built while {listing(waiting)}.")
        topics.append(ProgressTopic(OUT_OF_SEQUENCE, f"Built out of sequence: {_task_label(task)}", description,
                                    task_id, tuple(early[task_id])))
    return topics


def holding_back(plan: TaskPlan, task_id: str, state_of: dict[str, str]) -> list[str]:
    """What keeps ``task_id`` from going on: its finish-to-start predecessors not complete and its
    start-to-start ones not started, as ``'Name' (Id) is not complete`` phrases."""
    unfinished = [f"{plan.task(p).describe()} is not complete" for p in plan.predecessors(task_id, FINISH_START_TYPES)
                  if state_of[p] != COMPLETE]
    unstarted = [f"{plan.task(p).describe()} has not started" for p in plan.predecessors(task_id, (START_START,))
                 if state_of[p] not in (COMPLETE, IN_PROGRESS)]
    return unfinished + unstarted


def _behind_schedule_topics(states: TaskStates, capture_date: datetime.date) -> list[ProgressTopic]:
    topics = []
    for state in states.states:
        task = state.task
        if state.state == NOT_VISIBLE:
            continue
        seen = (f"detected {_share(state.n_detected, state.n_visible)} in view" if state.n_visible else
                "no element in view, the state follows from the task's successors")
        if task.finish is not None and task.finish.date() < capture_date and state.state != COMPLETE:
            due = f"was due to finish on {task.finish.date().isoformat()}"
        elif task.start is not None and task.start.date() < capture_date and state.state == NOT_STARTED:
            due = f"was due to start on {task.start.date().isoformat()}"
        else:
            continue
        description = (f"{task.describe()} {due} and is {state.state.replace('_', ' ')} at the capture of "
                       f"{capture_date.isoformat()}: {seen}.")
        topics.append(ProgressTopic(BEHIND_SCHEDULE, f"Behind schedule: {_task_label(task)}", description, task.id,
                                    tuple(task.element_ids)))
    return topics


def progress_bcf(model, elements: Sequence[PlannedElement], plan: TaskPlan, states: TaskStates,
                 cameras: Sequence[Camera], capture_date: datetime.date | None = None,
                 photo_dir: str | os.PathLike | None = None, model_file: str | None = None,
                 progress: ProgressCallback | None = None) -> ProgressBcf:
    """The capture's topics with their views and snapshots.

    Parameters
    ----------
    model : ifcopenshell.file
        For the IfcProject the topics refer to.
    elements : sequence of PlannedElement
        The planned elements, world frame; their meshes are drawn in the snapshots.
    plan : TaskPlan
    states : TaskStates
    cameras : sequence of Camera
        The capture's cameras, world frame.
    capture_date : datetime.date, optional
        Adds the behind-schedule topics.
    photo_dir : path-like, optional
        The photos the cameras' image names refer to, drawn behind the snapshots.
    model_file : str, optional
        The model's file name, for the topics' header.
    progress : ProgressCallback, optional
    """
    known = {element.id for element in elements}
    topics = [topic for topic in progress_topics(plan, states, capture_date)
              if any(element_id in known for element_id in topic.element_ids)]
    centroids = {element.id: element.centroid for element in elements}
    painter = SnapshotPainter(elements, photo_dir)
    views, snapshots = [], []
    for index, topic in enumerate(topics):
        report(progress, index / max(len(topics), 1), f"BCF snapshot {index + 1} of {len(topics)}")
        ids = [element_id for element_id in topic.element_ids if element_id in known]
        view = snapshot_view(cameras, np.mean([centroids[element_id] for element_id in ids], axis=0))
        views.append(view)
        snapshots.append(painter.png(view, ids, TOPIC_COLORS[topic.kind]))
    report(progress, 1.0, f"{len(topics)} BCF topics")
    projects = model.by_type("IfcProject")
    project = projects[0] if projects else None
    notes = [f"the photo {name} is not drawn behind its BCF snapshots: {reason}"
             for name, reason in painter.unreadable_photos.items()]
    if capture_date is None and any(task.start or task.finish for task in plan.tasks):
        notes.append("the BCF has no behind-schedule topics: give the capture date (--date) to compare the "
                     "schedule's dates with")
    return ProgressBcf(topics=topics, views=views, snapshots=snapshots,
                       project_name=(project.Name if project is not None and project.Name else model_file) or AUTHOR,
                       ifc_project_id=project.GlobalId if project is not None else None, model_file=model_file,
                       created=datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0), notes=notes)


def _task_label(task) -> str:
    return f"{task.name} ({task.identification})" if task.name and task.identification else task.name or task.id


def _share(count: int, total: int) -> str:
    """``"1 of the 4 elements"``, ``"1 of the 1 element"``."""
    return f"{count} of the {total} element{'' if total == 1 else 's'}"


def _key(kind: str) -> str:
    return kind.lower().replace(" ", "_")


def _xyz(vector: np.ndarray) -> dict[str, float]:
    return dict(zip("xyz", (float(value) for value in vector)))
