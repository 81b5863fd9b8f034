"""Small detection scenes built from boxes: walls of courses, occluders, random cameras."""

import numpy as np

from workface.core.cameras.camera import Camera, cam_from_world_look_at
from workface.core.cameras.rigs import rig_preset, workface_bbox
from workface.core.detection.pipeline import DetectionParameters
from workface.core.detection.surface_sampling import sample_meshes
from workface.core.planned import PlannedElement
from workface.core.synthetic.shapes import box_mesh


def box(element_id, low, high, step, material="brick"):
    vertices, faces = box_mesh(low, high)
    return PlannedElement(id=element_id, name=element_id, material=material, step=step,
                          vertices=vertices, faces=faces)


def wall_courses(origin, length, courses, unit=(0.2, 0.1, 0.06), joint=0.01, first_step=1, prefix="w"):
    """A straight wall along x, one course per step; joints thinner than a voxel so units share voxels."""
    elements = []
    for course in range(courses):
        offset = 0.5 * unit[0] * (course % 2)
        x = origin[0] - offset
        index = 0
        while x < origin[0] + length:
            low = np.array([max(x, origin[0]), origin[1], origin[2] + course * (unit[2] + joint)])
            high = np.array([min(x + unit[0], origin[0] + length), origin[1] + unit[1], low[2] + unit[2]])
            elements.append(box(f"{prefix}{course}-{index}", low, high, first_step + course))
            x += unit[0] + joint
            index += 1
    return elements


def random_scene(seed):
    """Walls, an occluding wall in front, overlapping units, random cameras near and far."""
    rng = np.random.default_rng(seed)
    elements = wall_courses((0.0, 0.0, 0.0), 0.8, 4, prefix="a")
    elements += wall_courses((0.1, 0.45, 0.0), 0.6, 3, first_step=2, prefix="b")
    # An occluding wall placed late, between the cameras and wall a.
    elements += [box("occluder", (0.2, -0.35, 0.0), (0.5, -0.3, 0.3), 5, material="cmu")]
    # Overlapping units: their voxels hold points of several elements.
    for index in range(3):
        low = rng.uniform([0.0, 0.0, 0.25], [0.6, 0.05, 0.3])
        elements.append(box(f"overlap{index}", low, low + rng.uniform(0.05, 0.15, 3), int(rng.integers(1, 6))))
    cameras = []
    for index in range(3):
        angle = rng.uniform(-2.6, -0.5)
        distance = rng.uniform(0.9, 3.4)
        eye = np.array([0.4 + distance * np.cos(angle), distance * np.sin(angle), rng.uniform(0.3, 1.2)])
        cam_from_world = cam_from_world_look_at(eye, rng.uniform([0.2, 0.0, 0.0], [0.6, 0.4, 0.2]))
        model, params = ("PINHOLE", [70.0, 72.0, 48.0, 36.0]) if index != 1 else (
            "OPENCV", [70.0, 70.0, 47.5, 36.5, -0.08, 0.01, 0.001, -0.002])
        cameras.append(Camera(f"i{index}", model, 96, 72, np.array(params), cam_from_world))
    built = int(rng.integers(1, 6))
    points, _ = sample_meshes([(e.vertices, e.faces) for e in elements if e.step <= built], 6000.0)
    # Noise plus a small misalignment, so points also land in face-adjacent cells outside V_k.
    points = points + rng.normal(0, 0.004, points.shape) + rng.normal(0, 0.012, 3)
    points = points[rng.random(len(points)) > 0.3]
    parameters = DetectionParameters(voxel_size=0.04, density=1500.0, max_distance=2.6,
                                     min_distance=0.0 if seed % 2 else 0.95)
    return elements, cameras, points, parameters


def work_face_scene():
    """Wall a (steps 1-6) beyond the 2.3 m visibility limit of the one camera, which sees wall b (steps 7-12);
    built: wall a and every other unit of step 7."""
    elements = wall_courses((0.0, 0.0, 0.0), 1.0, 6) + wall_courses((0.0, 0.9, 0.0), 1.0, 6, first_step=7, prefix="b")
    cam_from_world = cam_from_world_look_at(np.array([0.5, 2.5, 1.2]), np.array([0.5, 0.9, 0.15]))
    cameras = [Camera("i", "PINHOLE", 160, 120, np.array([120.0, 120.0, 80.0, 60.0]), cam_from_world)]
    step_7 = [e for e in elements if e.step == 7]
    built = [e for e in elements if e.step <= 6] + step_7[::2]
    cloud = sample_meshes([(e.vertices, e.faces) for e in built], 8000.0)[0]
    return elements, cameras, cloud


def group4_at_the_work_face(elements, built_through):
    """The group4 rig preset's cameras (``test`` preset) aimed at the work face of a plan built through
    ``built_through``, and the model's ``(2, 3)`` box."""
    boxes = np.array([[e.vertices.min(axis=0), e.vertices.max(axis=0)] for e in elements])
    steps = np.array([e.step for e in elements])
    model_box = np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])
    return rig_preset("group4", model_box, workface_bbox(boxes, steps, built_through)).cameras("test"), model_box
