"""The pass-rate belief by hand: evidence and the column fade with the steps, peers pool by column level (as much as
they agree), the horizon drops what no longer counts, and a checkpoint restores it exactly or is refused by name."""

import json

import numpy as np
import pytest

from trl_curriculum.belief import HORIZON_HALF_LIVES, PassRateBelief

G = 8.0


def belief(rows=10, **settings):
    defaults = dict(
        prior_strength=0.0,
        half_life_steps=10.0,
        column_half_life_steps=10.0,
        decay=1.0,
        peer_strength=0.0,
        peer_bandwidth=0.0,
    )
    return PassRateBelief(rows, **{**defaults, **settings})


def test_outcomes_fractional_by_default_or_thresholded_and_none_is_not_a_trial():
    normalised = np.array([[1.0, 0.5, np.nan, 0.0]])
    raw = normalised * 3
    assert [v.tolist() for v in PassRateBelief(1).outcomes(normalised, raw)] == [[1.5], [3.0]]
    thresholded = PassRateBelief(1, success_threshold=1.5).outcomes(normalised, raw)
    assert [v.tolist() for v in thresholded] == [[2.0], [3.0]]


def test_evidence_fades_with_the_steps_whether_or_not_the_prompt_is_seen_again():
    b = belief()
    b.observe(0, 0, [3], [8.0], [G])
    for step, weight in [(0, 1.0), (10, 0.5), (30, 0.125)]:
        rows, wins, losses = b.evidence_through(step)
        assert rows.tolist() == [3] and wins[0] == pytest.approx(8 * weight) and losses[0] == 0.0
    b.observe(20, 1, [3], [0.0], [G])  # seen again at step 20: the old 8 successes count a quarter by then
    rows, wins, losses = b.evidence_through(20)
    assert wins[0] == pytest.approx(2.0) and losses[0] == pytest.approx(8.0)
    horizon = HORIZON_HALF_LIVES * 10
    assert b.evidence_through(20 + horizon)[0].tolist() == [3]
    assert b.evidence_through(21 + horizon)[0].size == 0  # past the horizon: no evidence at all


def test_fading_by_table_or_one_by_one_gives_the_same_weights_and_a_long_half_life_builds_no_table():
    # whole ages come from a table of the weights up to the horizon; a half-life of ten million steps would need
    # 60 million entries, so its ages are faded one by one (it once allocated gigabytes at construction)
    ages = np.array([0, 1, 5, 59, 60, 61, 1000])
    for half_life in (10.0, 1e7):
        b = belief(half_life_steps=half_life, column_half_life_steps=half_life * 10)
        expected = np.where(ages > np.ceil(HORIZON_HALF_LIVES * half_life), 0.0, np.exp2(-ages / half_life))
        assert b.fade(ages).tolist() == expected.tolist() == b.fade(ages.astype(float)).tolist()
        assert b.column_weight(5) == float(np.exp2(-5 / (half_life * 10)))
    assert belief(half_life_steps=10.0)._fade_by_age is not None and belief(half_life_steps=1e7)._fade_by_age is None


def test_a_single_row_given_as_a_scalar_is_an_observation():
    b = belief()
    b.observe(0, 0, 5, 3.0, G)
    rows, wins, losses = b.evidence_through(0)
    assert rows.tolist() == [5] and wins.tolist() == [3.0] and losses.tolist() == [5.0]


def test_per_visit_decay_multiplies_earlier_evidence_on_a_revisit_only():
    b = belief(half_life_steps=None, decay=0.5)
    b.observe(0, 0, [1], [4.0], [4.0])
    assert b.evidence_through(50)[1].tolist() == [4.0]  # no fading in steps
    b.observe(1, 1, [1], [0.0], [4.0])
    rows, wins, losses = b.evidence_through(5)
    assert rows.tolist() == [1] and wins.tolist() == [2.0] and losses.tolist() == [4.0]
    assert b.through_key(0) == 1 and b.through_key(5) == 2


def test_the_column_is_evidence_about_step_0_and_fades_from_it_on_its_own_half_life():
    b = belief(rows=4, prior_strength=8.0)
    groups = b.groups(np.array([1.0, 1.0, 0.5, 0.0]))  # p0 = 0, 0, 0.5, 1
    at0 = b.at(0, groups)
    a, c = at0.full()
    assert a.tolist() == [0.5, 0.5, 4.5, 8.5] and c.tolist() == [8.5, 8.5, 4.5, 0.5]
    a, c = b.at(10, groups).full()  # one half-life: the column counts 4
    assert a.tolist() == [0.5, 0.5, 2.5, 4.5] and c.tolist() == [4.5, 4.5, 2.5, 0.5]
    a, c = b.at(HORIZON_HALF_LIVES * 10 + 1, groups).full()  # past the horizon: Jeffreys alone
    assert np.all(a == 0.5) and np.all(c == 0.5)
    flat = b.groups(np.full(4, 0.3))  # a column that tells prompts apart by nothing adds nothing
    assert np.all(b.at(0, flat).full()[0] == 0.5)
    fast = belief(rows=4, prior_strength=8.0, column_half_life_steps=2.0)
    assert fast.at(10, fast.groups(np.array([1.0, 1.0, 0.5, 0.0]))).full()[0][3] == 0.5 + 8 / 32


def test_a_recent_all_correct_group_outweighs_a_stale_column():
    # the audit's case: 1 of 8 at step 0 (a pass-rate column), then 8 of 8 at step 20
    groups_of = lambda b: b.groups(np.array([7 / 8, 0.0]))  # noqa: E731
    old = belief(rows=2, prior_strength=8.0, half_life_steps=None, column_half_life_steps=None, decay=0.8)
    new = belief(rows=2, prior_strength=8.0, half_life_steps=64.0, column_half_life_steps=8.0)  # the defaults
    means = {}
    for name, b in (("old", old), ("new", new)):
        b.observe(20, 0, [0], [8.0], [G])
        a, c = b.at(22, groups_of(b)).of(np.array([0]))
        means[name] = float(a[0] / (a[0] + c[0]))
    assert means["old"] == pytest.approx(9.5 / 17)  # Beta(9.5, 7.5): read as the frontier
    assert means["new"] > 0.8  # the column, 22 steps old, counts 1.2 failures against 7.8 fresh successes


def _level_pool(peer_strength=8.0, bandwidth=0.0):
    b = belief(rows=40, peer_strength=peer_strength, peer_bandwidth=bandwidth)
    difficulty = np.repeat([0.0, 0.5, 1.0], [10, 10, 20])  # levels p0 = 1, 0.5, 0 (20 prompts)
    return b, b.groups(difficulty)


def test_a_level_whose_observed_prompts_agree_moves_its_unseen_prompts():
    b, groups = _level_pool()
    b.observe(0, 0, [20, 21, 22, 23], [8.0, 8.0, 8.0, 7.0], [G] * 4)  # the p0 = 0 level, learnt
    at = b.at(1, groups)
    a, c = at.of(np.array([30, 5]))
    assert a[0] / (a[0] + c[0]) > 0.85 and a[0] + c[0] == pytest.approx(8.0)  # unseen: moves with its peers, worth 8
    assert a[1] == c[1] == 0.5  # another level: untouched (no bandwidth)


def test_peers_that_disagree_are_worth_little():
    b, groups = _level_pool()
    b.observe(0, 0, [20, 21, 22, 23], [8.0, 0.0, 8.0, 0.0], [G] * 4)  # solved or not: a mixed level
    a, c = b.at(1, groups).of(np.array([30]))
    assert a[0] + c[0] < 1.5  # about Jeffreys' one observation: the peers say "all or nothing"


def test_one_observed_prompt_tells_its_peers_nothing_and_is_not_counted_twice():
    b, groups = _level_pool()
    b.observe(0, 0, [20], [8.0], [G])
    at = b.at(0, groups)
    a, c = at.of(np.array([20, 30]))
    assert (a[0], c[0]) == (8.5, 0.5)  # its own evidence once, Jeffreys as base
    assert (a[1], c[1]) == (0.5, 0.5)


def test_the_peers_concentration_is_read_from_faded_evidence_without_bias():
    # 400 prompts whose pass rates spread as Beta(2, 2) (concentration 4), one group of 8 each, observed over 100
    # steps: their evidence has faded to 0.34-1 of its trials by step 100, but each rate is as noisy as its 8
    # completions made it; reading the faded trials as the noise's sample size overstates the concentration (~6)
    rng = np.random.default_rng(3)
    b = belief(rows=400, half_life_steps=64.0, peer_strength=1e6)
    rates = rng.beta(2.0, 2.0, 400)
    for step, rows in enumerate(np.array_split(rng.permutation(400), 100)):
        b.observe(step, step, rows, rng.binomial(8, rates[rows]).astype(float), np.full(rows.size, G))
    at = b.at(100, b.groups(None))
    concentration = at.group_alpha[0] + at.group_beta[0]  # an unseen prompt's base: Beta(k mu, k (1 - mu))
    assert 3.3 < concentration < 4.7


def test_the_kernel_carries_a_neighbouring_levels_evidence():
    near = {}
    for bandwidth in (0.0, 0.5):
        b, groups = _level_pool(bandwidth=bandwidth)
        b.observe(0, 0, [20, 21, 22, 23], [8.0, 8.0, 8.0, 8.0], [G] * 4)  # p0 = 0 learnt
        a, c = b.at(1, groups).of(np.array([15]))  # p0 = 0.5, a neighbour at distance 0.5
        near[bandwidth] = float(a[0] + c[0])
    assert near[0.0] == 1.0 and near[0.5] > 2.0


def test_folding_drops_rows_past_the_horizon_and_changes_no_belief():
    kept, pruned = belief(rows=50, half_life_steps=2.0), belief(rows=50, half_life_steps=2.0)
    for step in range(60):
        for b in (kept, pruned):
            b.observe(step, step, [step % 50], [float(step % 3)], [3.0])
        pruned.fold(step - 2)
    horizon = HORIZON_HALF_LIVES * 2
    assert pruned.rows.size <= horizon + 3 < 50  # 50 rows were observed; only the recent ones are kept
    groups = kept.groups(None)
    for step in (59, 70):
        one, two = kept.at(step, groups), pruned.at(step, groups)
        for name in ("rows", "alpha", "beta", "group_alpha", "group_beta", "group_free"):
            np.testing.assert_array_equal(getattr(one, name), getattr(two, name))


def test_a_peer_strength_below_jeffreys_one_observation_is_refused():
    # the peers' base is worth at least Jeffreys' one observation: 1e-9 pooled as much as 1, a jump from 0's none
    for refused in (1e-9, 0.5, -1.0, 2e6):
        with pytest.raises(ValueError, match=rf"0 \(no pooling\) or in \[1, 1e6\].*got {refused}"):
            belief(peer_strength=refused)
    for kept in (0.0, 1.0, 8.0):
        assert belief(peer_strength=kept).peer_strength == kept


def test_observations_with_more_successes_than_trials_are_refused():
    b = belief()
    with pytest.raises(ValueError, match=r"successes must lie in \[0, trials\], got 5.0 of 4.0"):
        b.observe(0, 0, [1], [5.0], [4.0])
    with pytest.raises(ValueError, match="finite"):
        b.observe(0, 0, [1], [np.inf], [4.0])


def _saved(b):
    meta, arrays = b.state_dict()
    return json.loads(json.dumps(meta)), dict(arrays)


def test_a_checkpoint_restores_the_same_belief_and_refuses_what_it_cannot_continue():
    b = belief(rows=20, prior_strength=4.0, peer_strength=8.0)
    for step in range(12):
        b.observe(step, step, [step, (step + 7) % 20], [float(step % 5), 2.0], [4.0, 4.0])
        b.fold(step - 2)
    meta, arrays = _saved(b)
    restored = belief(rows=20, prior_strength=4.0, peer_strength=8.0)
    restored.load_state_dict(meta, arrays, last_chunk_max=11, last_step_max=11)
    groups = b.groups(np.linspace(0, 1, 20))
    for name in ("rows", "alpha", "beta", "group_alpha"):
        np.testing.assert_array_equal(getattr(b.at(14, groups), name), getattr(restored.at(14, groups), name))
    changes = [("half_life_steps", 5.0), ("column_half_life_steps", 3.0), ("peer_strength", 2.0), ("decay", 0.9)]
    for key, value in changes + [("peer_bandwidth", 0.3)]:
        other = belief(rows=20, **{"prior_strength": 4.0, "peer_strength": 8.0, key: value})
        with pytest.raises(ValueError, match=f"{key}=.* but this run has {value}"):
            other.load_state_dict(meta, arrays, last_chunk_max=11, last_step_max=11)
    with pytest.raises(ValueError, match="field 'peer_strength' is missing"):
        restored.load_state_dict({k: v for k, v in meta.items() if k != "peer_strength"}, arrays, 11, 11)
    with pytest.raises(ValueError, match="last_step"):  # a step the checkpoint had not reached
        belief(rows=20, prior_strength=4.0, peer_strength=8.0).load_state_dict(meta, arrays, 11, 9)
    torn = {**arrays, "belief_wins_0": arrays["belief_trials_0"] + 1}
    with pytest.raises(ValueError, match=r"observation 0 \(belief_\*_0\): successes must lie in \[0, trials\]"):
        belief(rows=20, prior_strength=4.0, peer_strength=8.0).load_state_dict(meta, torn, 11, 11)
    earlier = {k: v for k, v in arrays.items() if k != "belief_squared_weight_trials"}  # an earlier version's
    with pytest.raises(ValueError, match="no squared-weight trials .* written by an earlier trl-curriculum"):
        belief(rows=20, prior_strength=4.0, peer_strength=8.0).load_state_dict(meta, earlier, 11, 11)
    inflated = {**arrays, "belief_squared_weight_trials": arrays["belief_squared_weight_trials"] + 5.0}
    with pytest.raises(ValueError, match="belief_squared_weight_trials' holds .* more than that row's trials"):
        belief(rows=20, prior_strength=4.0, peer_strength=8.0).load_state_dict(meta, inflated, 11, 11)
    late = {**arrays, "belief_last_seen": np.full_like(arrays["belief_last_seen"], 99)}
    with pytest.raises(ValueError, match="belief_last_seen"):
        belief(rows=20, prior_strength=4.0, peer_strength=8.0).load_state_dict(meta, late, 11, 11)


def test_a_checkpoint_whose_log_does_not_add_up_is_refused():
    """Fields that pass each check alone but not together: a resume from them would count chunks twice or fold
    evidence out of order."""
    b = belief(rows=20, half_life_steps=None)
    for step in range(6):
        b.observe(step, step, [step], [4.0], [4.0])
        b.fold(step - 2)
    meta, arrays = _saved(b)  # chunks 0-3 folded, 4-5 pending
    fresh = lambda: belief(rows=20, half_life_steps=None)  # noqa: E731
    fresh().load_state_dict(meta, arrays, 5, 5)
    emptied = ("successes", "failures", "squared_weight_trials")
    damaged = [
        ({**meta, "last_chunk": 3}, arrays, r"'folded' \(4\) and 'pending_steps' \(2 observations\) hold more chunks"),
        ({**meta, "folded": 9}, arrays, "hold more chunks than field 'last_chunk' \\(5\\)"),
        ({**meta, "last_step": 4, "pending_steps": [4, 4]}, arrays, None),  # consistent: two chunks at one step
        ({**meta, "pending_steps": [4, 4]}, arrays, r"'last_step' \(5\) is not the step of the newest pending"),
        (meta, {**arrays, "belief_last_seen": np.full(4, 4)}, r"belief_last_seen' holds step 4, not before the first"),
        (
            meta,
            {**arrays, **{f"belief_{name}": np.r_[0.0, arrays[f"belief_{name}"][1:]] for name in emptied}},
            "holds row 0 with no trials",
        ),
    ]
    for bad_meta, bad_arrays, message in damaged:
        if message is None:
            fresh().load_state_dict(bad_meta, bad_arrays, 5, 5)
            continue
        with pytest.raises(ValueError, match=message):
            fresh().load_state_dict(bad_meta, bad_arrays, 5, 5)


def test_a_state_dict_held_in_memory_is_not_changed_by_later_training():
    b = belief(rows=20, decay=0.5)
    b.observe(0, 0, [0], [4.0], [4.0])
    b.observe(3, 1, [0], [4.0], [4.0])
    b.fold(3)
    meta, arrays = b.state_dict()
    held = {key: value.copy() for key, value in arrays.items()}
    b.observe(3, 2, [0], [0.0], [4.0])
    b.fold(3)  # changes the evidence in place
    for key, value in arrays.items():
        np.testing.assert_array_equal(value, held[key], err_msg=key)


def test_bad_settings_are_refused():
    for settings, message in [
        (dict(half_life_steps=0.0), "curriculum_half_life_steps"),
        (dict(half_life_steps=float("inf")), "curriculum_half_life_steps"),
        (dict(column_half_life_steps=-1.0), "curriculum_column_half_life_steps"),
        (dict(peer_strength=-1.0), "curriculum_peer_strength"),
        (dict(peer_bandwidth=float("nan")), "curriculum_peer_bandwidth"),
        (dict(decay=0.0), "curriculum_posterior_decay"),
    ]:
        with pytest.raises(ValueError, match=message):
            PassRateBelief(4, **settings)


def test_the_evidence_carried_from_step_to_step_is_the_rebuilt_one_bit_for_bit():
    carried = belief(rows=60, half_life_steps=3.0, decay=0.9)
    rng = np.random.default_rng(4)
    for step in range(120):
        rows = rng.choice(60, 5, replace=False)
        carried.observe(step, step, rows, rng.integers(0, 5, 5).astype(float), np.full(5, 4.0))
        carried.fold(step - 3)
        through = step - 1
        got = carried.evidence_through(through)  # carried forward from the previous step's state
        carried._carried = None
        rebuilt = carried.evidence_through(through)  # from the base and the pending observations
        for a, b in zip(got, rebuilt):
            assert np.array_equal(a, b)


@pytest.mark.parametrize("delay, half_life", [(1, 2.0), (2, 2.0), (3, 2.0), (2, 500.0)])
def test_a_fold_that_takes_the_carried_state_makes_the_base_reapplying_makes(delay, half_life):
    # the draws carry the evidence a step or two ahead of the fold; taking it as the new base must give the base
    # that applying the same observations again gives, bit for bit, and the same beliefs ever after
    settings = dict(rows=80, half_life_steps=half_life, decay=0.9)
    drawn, plain = belief(**settings), belief(**settings)
    rng = np.random.default_rng(delay)
    groups = drawn.groups(None)
    for step in range(150):
        rows = rng.choice(80, 6, replace=False)
        outcome = rng.integers(0, 5, 6).astype(float)
        drawn.evidence_through(step - delay)  # what a draw at this step does first: it must leave the base alone
        for name in ("rows", "successes", "failures", "squared_weight_trials", "last_seen"):
            assert np.array_equal(getattr(drawn, name), getattr(plain, name)), (step, name)
        for b in (drawn, plain):
            b.observe(step, step, rows, outcome, np.full(6, 4.0))
            b.fold(step - delay)
        for name in ("rows", "successes", "failures", "squared_weight_trials", "last_seen"):
            assert np.array_equal(getattr(drawn, name), getattr(plain, name)), (step, name)
        one, two = drawn.at(step + 1 - delay, groups), plain.at(step + 1 - delay, groups)
        plain._carried = None  # plain folds by applying the observations again, never from a carried state
        assert np.array_equal(one.alpha, two.alpha) and np.array_equal(one.beta, two.beta)
    # with a short half-life the horizon dropped rows along the way (new arrays every fold); with a long one none
    assert (drawn.rows.size < 80) == (half_life < 10)


def test_the_sparse_evidence_is_each_rows_observations_faded_by_their_ages():
    # by hand, row by row: a row's evidence fades by 2^(-gap / half_life) between its observations (gone after a gap
    # past the horizon) and again up to the step asked; the sparse arrays (rows inserted in order as they are first
    # seen, several per chunk, anywhere in the sorted rows) must hold exactly that
    half_life = 5.0
    horizon = HORIZON_HALF_LIVES * half_life
    b = belief(rows=500, half_life_steps=half_life)
    rng = np.random.default_rng(7)
    log = []

    def faded(value, gap, power=1):  # power 2: a squared weight
        return 0.0 if gap > horizon else value * 2.0 ** (-power * gap / half_life)

    for step in range(40):
        rows = rng.choice(500, 9, replace=False)
        wins = rng.integers(0, 5, 9).astype(float)
        b.observe(step, step, rows, wins, np.full(9, 4.0))
        log += [(step, int(r), w) for r, w in zip(rows, wins)]
        b.fold(step - 2)
        through = step - 1
        expected = {}
        for seen, row, won in log:
            if seen <= through:
                last, old_wins, old_losses, old_squared = expected.get(row, (seen, 0.0, 0.0, 0.0))
                gap = seen - last
                expected[row] = (
                    seen,
                    faded(old_wins, gap) + won,
                    faded(old_losses, gap) + 4.0 - won,
                    faded(old_squared, gap, power=2) + 4.0,
                )
        expected = {
            row: (faded(w, through - last), faded(lo, through - last), faded(q, through - last, power=2))
            for row, (last, w, lo, q) in expected.items()
            if through - last <= horizon
        }
        got_rows, *got = b._faded_evidence(through)
        assert got_rows.tolist() == sorted(expected)
        for kind, values in enumerate(got):  # successes, failures, squared-weight trials
            want = [expected[r][kind] for r in got_rows.tolist()]
            assert values == pytest.approx(want, rel=1e-12, abs=1e-12), kind
