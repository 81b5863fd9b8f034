"""Registration to the plan as built through each step: which prefixes are tried."""

from workface.core.registration.prefixes import prefix_steps


def test_every_step_but_the_last_is_a_prefix_of_a_short_plan():
    # The whole plan (step 10) is registered before the prefixes, so it is not one of them.
    assert prefix_steps(range(1, 11)) == list(range(1, 10))


def test_a_long_plan_gets_prefixes_spread_from_its_first_step():
    steps = prefix_steps(range(1, 58), count=12)
    assert len(steps) == 12
    assert steps[0] == 1 and steps[-1] == 56
    assert steps == sorted(set(steps))


def test_repeated_and_unordered_steps_count_once():
    assert prefix_steps([3, 1, 1, 2, 3]) == [1, 2]
