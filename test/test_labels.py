"""Preference labels of hand-made episodes against values worked out by hand from the reference
procedure (myoe-method.md, "Preference labels")."""

import numpy as np
import pytest

from myoe_agent.core.data.labels import (
    LabelConfig,
    is_positive,
    label_episode,
    latch_success,
    preference_labels,
    preference_mask,
)

HALF = LabelConfig(discount=0.5, threshold=0.2, failure_decay=0.5)


def s(*bits):
    return np.array(bits, bool)


def test_success_decays_backwards_and_steps_after_it_are_neutral():
    # M_3 = 1 (success), M_2 = 0.5, M_1 = 0.25 (>= thr 0.2); rows 4, 5 follow the last success
    rho = preference_labels(s(0, 0, 0, 1, 0, 0), is_expert=False, config=HALF)
    np.testing.assert_allclose(rho, [0, 0.25, 0.5, 1, 0, 0])
    np.testing.assert_array_equal(preference_mask(rho), [0, 1, 1, 1, 0, 0])


def test_threshold_cuts_small_labels():
    cut = LabelConfig(discount=0.5, threshold=0.3, failure_decay=0.5)
    rho = preference_labels(s(0, 0, 0, 1, 0, 0), is_expert=False, config=cut)
    np.testing.assert_allclose(rho, [0, 0, 0.5, 1, 0, 0])


def test_a_later_success_restarts_the_recursion():
    # t=4: 1; t=3: 0.5; t=2: 0.25; t=1: max(0.125, 1) = 1
    rho = preference_labels(s(0, 1, 0, 0, 1, 0), is_expert=False, config=HALF)
    np.testing.assert_allclose(rho, [0, 1, 0.25, 0.5, 1, 0])


def test_reference_defaults():
    rho = preference_labels(s(0, 0, 0, 1, 0, 0), is_expert=False)
    np.testing.assert_allclose(rho, [0, 0.999 ** 2, 0.999, 1, 0, 0], rtol=1e-6)


def test_failed_episode_gets_growing_negative_labels():
    np.testing.assert_allclose(preference_labels(s(0, 0, 0, 0), False, HALF),
                               [0, -0.25, -0.5, -1])
    np.testing.assert_allclose(preference_labels(s(0, 0, 0), False),
                               [0, -0.97, -1], rtol=1e-6)
    assert not preference_mask(preference_labels(s(0, 0, 0), False)).any()


def test_expert_episode_is_positive_everywhere_but_the_first_step():
    np.testing.assert_allclose(preference_labels(s(0, 0, 0, 0), True, HALF), [0, 1, 1, 1])
    np.testing.assert_allclose(preference_labels(s(0, 0, 1, 0), True, HALF), [0, 1, 1, 1])


def test_reference_mode_labels_a_failed_expert_episode_as_failed():
    strict = LabelConfig(discount=0.5, threshold=0.2, failure_decay=0.5,
                         expert_needs_success=True)
    np.testing.assert_allclose(preference_labels(s(0, 0, 0, 0), True, strict),
                               [0, -0.25, -0.5, -1])
    np.testing.assert_allclose(preference_labels(s(0, 0, 1, 0), True, strict), [0, 1, 1, 1])


def test_one_step_episode():
    np.testing.assert_array_equal(preference_labels(s(1), False), [0])


def test_label_episode_adds_the_label_columns():
    episode = {"success": s(0, 0, 1, 0), "reward": np.zeros(4, np.float32)}
    labelled = label_episode(episode, is_expert=False, config=HALF)
    np.testing.assert_array_equal(labelled["has_succeeded"], [0, 0, 1, 1])
    np.testing.assert_array_equal(labelled["is_expert"], [0, 0, 0, 0])
    np.testing.assert_allclose(labelled["rho"], [0, 0.5, 1, 0])
    assert labelled["rho"].dtype == np.float32 and labelled["has_succeeded"].dtype == bool
    assert is_positive(labelled) and "rho" not in episode
    failed = label_episode({"success": s(0, 0), "reward": np.zeros(2, np.float32)}, False)
    assert not is_positive(failed)
    assert is_positive(label_episode({"success": s(0, 0), "reward": np.zeros(2)}, True))


def test_latch_success():
    np.testing.assert_array_equal(latch_success(s(0, 1, 0, 0)), [0, 1, 1, 1])


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="1-d"):
        preference_labels(np.zeros((2, 2), bool), False)
    with pytest.raises(ValueError, match="discount"):
        LabelConfig(discount=0.0)
    with pytest.raises(ValueError, match="failure_decay"):
        LabelConfig(failure_decay=1.5)
