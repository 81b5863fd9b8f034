"""Table 2 for Workface: aggregate case results into rows, beside the paper's numbers.

Writes ``evaluation.json`` (the rows, in the documented schema) and ``evaluation.md`` (the
table, the P distributions and the margin to the threshold, and the timings).
"""

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from workface.core.cameras.camera import CAMERA_PRESETS
from workface.core.io.atomic_files import write_json_atomic

#: The paper's Table 2: reconstructions, min / avg / max P, mistaken steps, bricks and CMUs
#: not selected.
PAPER_TABLE2 = {
    "morning": (8, 0.429, 0.744, 0.995, 0, 0, 0),
    "afternoon": (18, 0.502, 0.830, 1.0, 0, 0, 0),
    "evening": (8, 0.497, 0.702, 0.881, 0, 0, 0),
    "simulation": (57, 0.289, 0.831, 1.0, 0, 0, 0),
    "sim. occluded": (2, 0.0, 0.585, 1.0, 2, 1, 0),
}

#: Which paper row a Workface setting reproduces.
PAPER_ROW_OF_SETTING = {
    "physical morning": "morning",
    "physical noon": "afternoon",
    "physical evening": "evening",
    "simulation": "simulation",
    "sim. occluded": "sim. occluded",
}

STAGES = ("render", "reconstruct", "detect")
#: A set's registered cameras this close (m) to the rendered ones count as registered in place.
IN_PLACE_CAMERA_ERROR = 0.05
#: How the registration's warning begins where the plan order chose a pose against the geometric ranking (a pose
#: taken for its clearly closer fit to the plan is the geometry's choice).
PLAN_ORDER_CHOICE = "chose an alternative pose"
ROW_KEYS = ("setting", "model", "reconstructions", "min_p", "avg_p", "max_p", "mistaken_steps",
            "bricks_not_selected", "cmus_not_selected", "seconds")


def paper_row(setting: str) -> dict | None:
    """The paper's row for ``setting`` as a dict with the row keys, or None."""
    name = PAPER_ROW_OF_SETTING.get(setting)
    if name is None:
        return None
    values = dict(zip(ROW_KEYS[2:9], PAPER_TABLE2[name]))
    return {"setting": name, **values}


def aggregate(results: Sequence[dict]) -> list[dict]:
    """One row per (setting, model, camera preset) over the case results.

    Rows come in the order their setting and model were first seen, the presets of one setting
    next to each other: a setting photographed at two image sizes is two experiments, side by side.

    Parameters
    ----------
    results : sequence of dict
        Case records with ``case``, ``score`` and ``seconds`` (see ``runner.run_case``).
    """
    groups: dict[tuple[str, str], dict[str, list[dict]]] = {}
    for result in results:
        case = result["case"]
        groups.setdefault((case["setting"], case["model"]), {}).setdefault(case["preset"], []).append(result)
    return [_row(setting, model, group) for (setting, model), by_preset in groups.items()
            for group in by_preset.values()]


def _row(setting: str, model: str, group: list[dict]) -> dict:
    current_p = np.array([p for r in group for p in r["score"]["current_p"]], dtype=np.float64)
    seconds = {stage: float(sum(r["seconds"].get(stage, 0.0) for r in group)) for stage in STAGES}
    row = {
        "setting": setting,
        "model": model,
        "reconstructions": len(group),
        "min_p": _rounded(current_p.min()) if current_p.size else None,
        "avg_p": _rounded(current_p.mean()) if current_p.size else None,
        "max_p": _rounded(current_p.max()) if current_p.size else None,
        "mistaken_steps": sum(bool(r["score"]["mistaken"]) for r in group),
        "bricks_not_selected": sum(r["score"]["not_selected"].get("brick", 0) for r in group),
        "cmus_not_selected": sum(r["score"]["not_selected"].get("cmu", 0) for r in group),
        "seconds": round(sum(seconds.values()), 1),
        "seconds_by_stage": {stage: round(value, 1) for stage, value in seconds.items()},
        "seconds_per_case": seconds_per_case(group),
        "capture": capture(group[0]["case"]),
        "paper": paper_row(setting),
    }
    unposed = [r for r in group if without_poses(r["case"])]
    if unposed:
        row["registration"] = registration_summary(unposed)
    return row


def without_poses(case: dict) -> bool:
    """Whether a case (a case record's ``case``) was reconstructed without the rendered poses."""
    return case["rig"] == "tripod12" or not case.get("known_poses", True)


def seconds_per_case(group: Sequence[dict]) -> dict:
    """Median seconds of one case per stage, and from photos to materials list (reconstruct + detect)."""
    medians = {stage: _rounded(np.median([r["seconds"].get(stage, 0.0) for r in group])) for stage in STAGES}
    to_materials = [r["seconds"].get("reconstruct", 0.0) + r["seconds"].get("detect", 0.0) for r in group]
    return medians | {"photos_to_materials": _rounded(np.median(to_materials))}


def capture(case: dict) -> dict:
    """The rig and image size that photographed a case (``case``: a case record's ``case``)."""
    width, height = CAMERA_PRESETS[case["preset"]][:2]
    return {"rig": case["rig"], "width": width, "height": height}


def registration_summary(group: Sequence[dict]) -> dict:
    """How a setting's sets without poses were registered.

    ``group``: their case records (``runner.run_case``); those without a ``registration`` failed to
    reconstruct or to register. The image counts cover the records that hold them. ``flagged`` counts
    the registered sets with a mistaken step whose report's evidence check was insufficient, and
    ``right_flagged`` those with the step right whose check was insufficient all the same (None where a
    record predates the verdict).
    """
    registrations = [r["registration"] for r in group if "registration" in r]
    errors = np.array([r["camera_error_m"] for r in registrations], dtype=np.float64)
    counted = [r for r in registrations if "images" in r]
    # A record without symmetric turns was not checked for symmetry: it counts as unchecked.
    checked = [r["symmetric_turns_deg"] for r in registrations if "symmetric_turns_deg" in r]
    mistaken = [r for r in group if "registration" in r and r["score"]["mistaken"]]
    judged = [r for r in mistaken if "verdict" in r]
    right = [r for r in group if "registration" in r and not r["score"]["mistaken"]]
    return {"sets": len(group),
            "not_registered": len(group) - len(registrations),
            "images": sum(r["images"] for r in counted) if counted else None,
            "registered_images": sum(r["registered_images"] for r in counted) if counted else None,
            "in_place": int((errors <= IN_PLACE_CAMERA_ERROR).sum()),
            "median_camera_error_m": _rounded(np.median(errors)) if errors.size else None,
            "chosen_by_plan_order": sum(any(w.startswith(PLAN_ORDER_CHOICE) for w in r["warnings"])
                                        for r in registrations),
            "checked_for_symmetry": len(checked),
            "symmetric": sum(bool(turns) for turns in checked),
            "mistaken_registered": len(mistaken),
            "flagged": (sum(r["verdict"] == "insufficient" for r in judged)
                        if len(judged) == len(mistaken) else None),
            "right_flagged": (sum(r["verdict"] == "insufficient" for r in right)
                              if all("verdict" in r for r in right) else None)}


def _rounded(value: float) -> float:
    return round(float(value), 3)


#: The report's name for the paper's detection method (Workface's modes go by their options' names).
PAPER_METHOD = "the paper's method"


def detection_method(case: dict) -> str:
    """The detection a case record's ``case`` used: the paper's method or one of Workface's modes."""
    modes = [name for flag, name in (("occlusion_aware", "occlusion-aware"), ("nearest_surface", "nearest-surface"))
             if case.get(flag)]
    return ", ".join(modes) or PAPER_METHOD


def by_detection_method(results: Sequence[dict]) -> dict[str, list[dict]]:
    """The case records grouped by :func:`detection_method`, the paper's method first."""
    groups: dict[str, list[dict]] = {PAPER_METHOD: []}
    for result in results:
        groups.setdefault(detection_method(result["case"]), []).append(result)
    return {method: group for method, group in groups.items() if group}


def margins_by_method(results: Sequence[dict], threshold: float) -> dict[str, dict]:
    """:func:`margins` of each detection method's cases, the paper's method first."""
    return {method: margins(group, threshold) for method, group in by_detection_method(results).items()}


def margins(results: Sequence[dict], threshold: float) -> dict:
    """The distributions of P for built and not-built elements, and their margins to the threshold."""
    present = np.array([p for r in results for p in r["score"]["present_p"]], dtype=np.float64)
    absent = np.array([p for r in results for p in r["score"]["absent_p"]], dtype=np.float64)
    current = np.array([p for r in results for p in r["score"]["current_p"]], dtype=np.float64)
    return {
        "threshold": threshold,
        "reconstructions": len(results),
        "current_step_min_p": _rounded(current.min()) if current.size else None,
        "current_step_margin": _rounded(current.min() - threshold) if current.size else None,
        "absent_max_p": _rounded(absent.max()) if absent.size else None,
        "absent_margin": _rounded(threshold - absent.max()) if absent.size else None,
        "present_below_threshold": int((present < threshold).sum()),
        "present_count": int(present.size),
        "absent_above_threshold": int((absent >= threshold).sum()),
        "absent_count": int(absent.size),
    }


def row_label(row: dict, rows: Sequence[dict]) -> str:
    """``row``'s setting, with its image size where ``rows`` hold the setting at more than one."""
    captures = {(r["capture"]["width"], r["capture"]["height"]) for r in rows
                if (r["setting"], r["model"]) == (row["setting"], row["model"])}
    if len(captures) == 1:
        return row["setting"]
    return f"{row['setting']}, {row['capture']['width']} x {row['capture']['height']}"


def _timing_lines(rows: Sequence[dict]) -> list[str]:
    """The "Time per case" section: each row's median seconds, with the rig and image size of its cases."""
    lines = ["## Time per case", "",
             "Medians over a row's cases, in seconds; photos to materials list is reconstruct + detect (the renders "
             "stand in for the site photos). Rigs: `workface`, 4 cameras facing the work face with known poses; "
             "`tripod12`, a stereo camera at 6 heights on one tripod, 12 photos without poses; `group4` and "
             "`around8`, the rig presets (4 photos facing the work face 17.5° apart, 8 photos around the model "
             "45° apart), without poses.", "",
             "| setting | rig, images | render | reconstruct | detect | photos to materials list |",
             "|---|---|---|---|---|---|"]
    for row in rows:
        median, shot = row["seconds_per_case"], row["capture"]
        lines.append(f"| {row_label(row, rows)} | {shot['rig']}, {shot['width']} x {shot['height']} | "
                     f"{median['render']:.1f} | {median['reconstruct']:.1f} | {median['detect']:.1f} | "
                     f"{median['photos_to_materials']:.1f} |")
    return lines + [""]


def _against(p: float | None, threshold: float) -> str:
    """``p`` beside the threshold in words: "P 0.531, 0.281 above the threshold 0.25"."""
    if p is None:
        return "P: none scored"
    side = "above" if p >= threshold else "below"
    return f"P {p}, {abs(p - threshold):.3f} {side} the threshold {threshold}"


def write_json(path: Path, payload) -> Path:
    """Write ``payload`` as indented JSON, atomically."""
    return write_json_atomic(path, payload, indent=2)


def histogram_name(method: str) -> str:
    """File name of a detection method's P histogram: ``evaluation-p-histogram[-mode].png``."""
    if method == PAPER_METHOD:
        return "evaluation-p-histogram.png"
    return f"evaluation-p-histogram-{method.replace(', ', '-')}.png"


def plot_distributions(results: Sequence[dict], threshold: float, path: Path, method: str = PAPER_METHOD) -> Path:
    """Histogram of P for built (present) and not-built (absent) elements, with the threshold."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    present = [p for r in results for p in r["score"]["present_p"]]
    absent = [p for r in results for p in r["score"]["absent_p"]]
    figure, axes = plt.subplots(figsize=(6.4, 3.6), dpi=120)
    bins = np.linspace(0.0, 1.0, 41)
    axes.hist(present, bins=bins, alpha=0.7, color="#2e9e44", label=f"built ({len(present)})")
    axes.hist(absent, bins=bins, alpha=0.7, color="#c8312b", label=f"not built ({len(absent)})")
    axes.axvline(threshold, color="black", linestyle="--", label=f"threshold {threshold}")
    axes.set_xlabel("P = O / (O + E) at the element's own step")
    axes.set_ylabel("elements")
    axes.set_yscale("log")
    axes.set_title(f"{method} ({len(results)} reconstructions)", fontsize=10)
    axes.legend()
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    plt.close(figure)
    return path


def markdown(rows: Sequence[dict], margin_by_method: dict[str, dict], total_seconds: float, figures: Sequence[str],
             command: str) -> str:
    """The evaluation report as Markdown (``margin_by_method``: :func:`margins_by_method`)."""
    lines = ["# Workface evaluation: Table 2 reproduced", "",
             f"Made with `{command}` (total {total_seconds / 60:.1f} min).", "",
             "| setting | model | # rec. | min P | avg P | max P | mistaken steps | bricks not sel. "
             "| CMUs not sel. | s (render / reconstruct / detect) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for number, row in enumerate(rows):
        stages = " / ".join(f"{row['seconds_by_stage'][s]:.0f}" for s in STAGES)
        lines.append(_table_line(row | {"setting": row_label(row, rows)}, "Workface", stages))
        following = rows[number + 1] if number + 1 < len(rows) else {}
        last_of_setting = (following.get("setting"), following.get("model")) != (row["setting"], row["model"])
        if row["paper"] is not None and last_of_setting:
            lines.append(_table_line(row["paper"] | {"model": "paper"}, "paper", ""))
    lines += ["", "## Margin to the threshold", "",
              "Built elements at their own step below the threshold are expected: in a scene built past their "
              "step, the later units hide many of them, and the plan traversal reads a step only while no later "
              "step is detected.", ""]
    for method, margin in margin_by_method.items():
        threshold = margin["threshold"]
        lines += [f"With {method} ({margin['reconstructions']} reconstructions):", "",
                  f"- current-step elements: min {_against(margin['current_step_min_p'], threshold)}",
                  f"- elements not yet built: max {_against(margin['absent_max_p'], threshold)}; "
                  f"{margin['absent_above_threshold']} of {margin['absent_count']} at or above it",
                  f"- built elements at their own step: {margin['present_below_threshold']} of "
                  f"{margin['present_count']} below the threshold", ""]
    lines += _timing_lines(rows)
    registered = [row for row in rows if "registration" in row]
    if registered:
        lines += ["## Registration of the sets without poses", "",
                  f"Cameras within {IN_PLACE_CAMERA_ERROR * 100:g} cm of the rendered ones count as in place; a set "
                  "registered elsewhere with its step right is a symmetric built part's turn (a lone block, a "
                  "straight row). The plan order chose against the geometric ranking where counted. Symmetric: "
                  "the sets whose registration reported that a turn lays the cloud on the same elements, of "
                  "those checked (records made before that check are not). Not registered: the sets whose "
                  "reconstruction or registration to the plan failed (they count as mistaken steps above). "
                  "Images: registered of taken, in the registered sets (– where the records predate the count). "
                  "Mistaken: the registered sets whose step was mistaken, and of them those the report flagged "
                  "(its evidence check insufficient, so `workface detect` exits with code 3); the others are "
                  "confident mistakes. Right, flagged: the registered sets whose step was right and whose "
                  "evidence check was insufficient all the same (false alarms).",
                  "",
                  "| setting | sets | not registered | images | in place | median camera error (m) "
                  "| chosen by plan order | symmetric | mistaken (flagged) | right, flagged |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        lines += [_registration_line(row_label(row, rows), row["registration"]) for row in registered]
        lines.append("")
    lines += [f"![{Path(figure).stem}]({figure})" for figure in figures]
    return "\n".join(lines) + "\n"


def _registration_line(label: str, summary: dict) -> str:
    images = "–" if summary["images"] is None else f"{summary['registered_images']} of {summary['images']}"
    error = "–" if summary["median_camera_error_m"] is None else f"{summary['median_camera_error_m']:g}"
    return (f"| {label} | {summary['sets']} | {summary['not_registered']} | {images} | {summary['in_place']} "
            f"| {error} | {summary['chosen_by_plan_order']} | {_symmetric_cell(summary)} | {_mistaken_cell(summary)} "
            f"| {'–' if summary['right_flagged'] is None else summary['right_flagged']} |")


def _mistaken_cell(summary: dict) -> str:
    flagged = "–" if summary["flagged"] is None else f"{summary['flagged']} flagged"
    return f"{summary['mistaken_registered']} ({flagged})"


def _symmetric_cell(summary: dict) -> str:
    checked = summary["checked_for_symmetry"]
    return "–" if checked == 0 else f"{summary['symmetric']} of {checked}"


def _table_line(row: dict, source: str, stages: str) -> str:
    def number(value):
        return "–" if value is None else f"{value:g}"

    setting = row["setting"] if source == "Workface" else f"*paper: {row['setting']}*"
    return (f"| {setting} | {row['model']} | {row['reconstructions']} | {number(row['min_p'])} "
            f"| {number(row['avg_p'])} | {number(row['max_p'])} | {row['mistaken_steps']} "
            f"| {row['bricks_not_selected']} | {row['cmus_not_selected']} | {stages} |")
