"""What each operator needs before it can act, as the reason it cannot (None when it can).

An operator's ``poll`` returns ``needs(cls, reason)``: the button greys out and its tooltip
says why, so nothing acts on a scene without a model, photos or a result.
"""

from . import background_job, model_session


def needs(operator_class, reason: str | None) -> bool:
    """``poll``'s answer for ``reason``, shown as the button's tooltip when there is one."""
    if reason is not None:
        operator_class.poll_message_set(reason)
    return reason is None


def no_job() -> str | None:
    return "a Workface job is running" if background_job.is_running() else None


def model_open(context) -> str | None:
    """The scene has IFC element objects."""
    return None if model_session.current().element_objects(context.scene) else "open an IFC first"


def elements(context) -> str | None:
    """The scene has IFC element objects (and no job is changing them)."""
    return model_open(context) or no_job()


def selected_elements(context) -> str | None:
    """Some IFC element objects are selected."""
    missing = elements(context)
    if missing is not None:
        return missing
    if not any(obj.workface.global_id for obj in context.selected_objects):
        return "select the elements to tag first"
    return None


def tagged_elements(context) -> str | None:
    """Some element has a plan step."""
    missing = elements(context)
    if missing is not None:
        return missing
    if not any(obj.workface.step for obj in model_session.current().element_objects(context.scene)):
        return "tag the elements or derive the plan first"
    return None


def check_failures(context) -> str | None:
    """The last model check found elements that fail it."""
    props = context.scene.workface
    if not props.model_checked:
        return "check the model first"
    return None if any(item.failure_count for item in props.model_check) else "no element fails the check"


def photos_folder(context) -> str | None:
    """A photos folder is chosen."""
    return no_job() or (None if context.scene.workface.photos_dir else "choose the photos folder first")


def result(context) -> str | None:
    """A detection result is shown."""
    return None if context.scene.workface.has_result else "detect progress first"


def tasks(context) -> str | None:
    """The last detection has task states."""
    return None if len(context.scene.workface.tasks) else "detect progress first"
