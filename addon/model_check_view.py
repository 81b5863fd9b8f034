"""The model check in the scene: ``workface.ids`` run on the session's model, its verdict kept per specification.

:func:`check` runs :func:`workface.ifc_tools.model_check.check_model` (what ``workface check`` runs) on the
model in memory, after writing the objects' tags into it, so the check sees the tags the planner sees.
Each specification's result is kept in the scene (``workface.model_check``) for the Model panel, with the
GlobalIds of its failing elements, which :func:`select_failures` selects, and a digest of the tags it saw, so
the panel can say when tagging has made the result out of date (:func:`is_stale`).
"""

import hashlib

from . import step_view, tag_sync


def check(ifc, scene):
    """Check the session's model and keep the result in the scene; returns the ``ModelCheck``."""
    # Imported on use: ifctester takes a moment to import, and enabling the add-on should not wait for it.
    from workface.ifc_tools.model_check import check_model

    model = ifc.require(scene)
    tag_sync.sync_model_from_objects(ifc, scene)
    result = check_model(model, ifc.get_path(scene))
    _store(scene, result, tags_digest(ifc.element_objects(scene)))
    return result


def tags_digest(objects) -> str:
    """A digest of the element objects' GlobalIds, steps and materials: it changes when any tag does."""
    lines = sorted(f"{obj.workface.global_id} {obj.workface.step} {obj.workface.material}" for obj in objects)
    return hashlib.sha256("\n".join(lines).encode()).hexdigest()


def is_stale(ifc, scene) -> bool:
    """Whether the tags changed since the last check."""
    props = scene.workface
    return props.model_checked and props.model_check_tags != tags_digest(ifc.element_objects(scene))


def _store(scene, result, digest: str) -> None:
    """Keep each specification of ``result`` (a ``ModelCheck``) in ``scene.workface.model_check``, and ``digest``
    (:func:`tags_digest`) of the tags it checked."""
    props = scene.workface
    props.model_check.clear()
    for specification in result.specifications:
        item = props.model_check.add()
        item.name, item.applicable = specification.name, specification.applicable
        item.failure_count = len(specification.failures)
        item.global_ids = " ".join(failure.global_id for failure in specification.failures)
        item.reason = min((failure.reason for failure in specification.failures), default="")
        item.instructions = specification.instructions
    props.model_check_tags = digest
    props.model_checked = True


def clear(scene) -> None:
    """Forget the last check (another model was opened)."""
    scene.workface.model_check.clear()
    scene.workface.model_checked = False


def verdict(scene) -> str:
    """``passes all 4 specifications`` or ``fails 1 of 4 specifications``, as ``workface check`` ends."""
    items = scene.workface.model_check
    failed = sum(1 for item in items if item.failure_count)
    return f"fails {failed} of {len(items)} specifications" if failed else f"passes all {len(items)} specifications"


def failing_global_ids(scene, specification: str = "") -> list[str]:
    """The GlobalIds failing ``specification`` (every failing one when empty), each once, in check order."""
    ids = [global_id for item in scene.workface.model_check if not specification or item.name == specification
           for global_id in item.global_ids.split()]
    return list(dict.fromkeys(ids))


def select_failures(ifc, scene, view_layer, specification: str = "") -> int:
    """Select exactly the element objects failing ``specification`` (any, when empty); return how many."""
    return step_view.select_global_ids(ifc, scene, view_layer, failing_global_ids(scene, specification))
