"""The evidence of made-up detected states: a sufficient state's figures, changed one at a time."""

from workface.core.detection.evidence import Evidence, EvidenceThresholds, shortfalls


def figures(**changes):
    """The figures of a sufficient state, with ``changes``."""
    base = dict(n_reach_points=10_000, n_judged_points=2_000, n_ground_points=5_000, near_share=0.95, residual=0.002,
                ground_offset=0.0, n_placed=6, n_built_seen=6, n_built_detected=6, n_answer=7, n_seen=7,
                current_step=4, threshold=0.25, margin_steps=(4, 4), marginal=(), voxel_size=0.0254)
    return {**base, **changes}


def evidence_with(n_beside_points=0, **changes):
    """The evidence of a sufficient state with ``changes`` to its figures."""
    thresholds = EvidenceThresholds()
    return Evidence(**figures(**changes), thresholds=thresholds,
                    shortfalls=shortfalls(thresholds, **figures(**changes)), n_beside_points=n_beside_points)
