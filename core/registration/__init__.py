"""Bringing an as-built cloud into the BIM frame, without manual picking.

``alignment`` (the similarity transform and its quality verdict), ``automatic`` (feature and levelled
hypotheses refined by ICP), ``levelled_search`` (poses standing on a level of the plan), ``prefixes``
(the plan as built through each step), ``symmetry`` (turns of a symmetric built part), ``plan_order``
(the pose whose progress board follows the plan order best).
"""
