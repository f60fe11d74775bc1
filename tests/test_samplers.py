import numpy as np
import pytest

from trl_curriculum import samplers
from trl_curriculum.layout import ChunkLayout
from trl_curriculum.samplers import (
    GaussianCurriculumSampler,
    NaiveCurriculumSampler,
    SortedDifficulty,
    UniformSampler,
)
from trl_curriculum.schedules import gaussian_probabilities


def first_draw_frequencies(sorted_difficulty, mu, sigma, k, draws, seed=0):
    rng = np.random.default_rng(seed)
    counts = np.zeros(len(sorted_difficulty))
    for _ in range(draws):
        picked = sorted_difficulty.draw(mu, sigma, k, rng)
        assert len(set(picked.tolist())) == k
        counts[picked[0]] += 1
    return counts / draws


def test_exact_window_draw_follows_the_gaussian():
    d = np.random.default_rng(1).random(60)
    freq = first_draw_frequencies(SortedDifficulty(d), mu=0.3, sigma=0.1, k=3, draws=20000)
    np.testing.assert_allclose(freq, gaussian_probabilities(d, 0.3, 0.1), atol=0.012)


@pytest.mark.parametrize("rounds", [samplers._REJECTION_ROUNDS, 1])
def test_rejection_draw_follows_the_gaussian(monkeypatch, rounds):
    # 20k rows, sigma 0.3: the window is the whole set, so blocks + rejection are used (and the exact fallback
    # finishes when rejection is cut short).
    monkeypatch.setattr(samplers, "_REJECTION_ROUNDS", rounds)
    d = np.random.default_rng(2).random(20000)
    sd = SortedDifficulty(d)
    freq = first_draw_frequencies(sd, mu=0.8, sigma=0.3, k=4, draws=6000)
    bins = np.minimum((d * 10).astype(int), 9)
    expected = np.bincount(bins, weights=gaussian_probabilities(d, 0.8, 0.3), minlength=10)
    observed = np.bincount(bins, weights=freq, minlength=10)
    np.testing.assert_allclose(observed, expected, atol=0.02)


def test_tiny_sigma_draws_the_nearest_rows():
    d = np.linspace(0, 1, 101)
    picked = SortedDifficulty(d).draw(0.5, 1e-9, 3, np.random.default_rng(0))
    assert sorted(picked.tolist()) == [49, 50, 51]


def layout(rows=40, unique=4, gens=2, repeat=1, accum=1):
    return ChunkLayout(rows, unique, gens, repeat, accum)


def chunks_of(stream, lay):
    per_chunk = lay.prompts_per_chunk * lay.num_generations * lay.repeat_count
    return [stream[i : i + per_chunk] for i in range(0, len(stream), per_chunk)]


@pytest.mark.parametrize("cls", [GaussianCurriculumSampler, NaiveCurriculumSampler, UniformSampler])
def test_stream_has_repeat_sampler_layout(cls):
    lay = layout(rows=30, unique=3, gens=2, repeat=3)
    sampler = cls(lay, np.linspace(0, 1, 30), total_steps=20)
    stream = list(sampler)
    assert len(stream) == len(sampler) == 10 * 3 * 2 * 3
    for chunk in chunks_of(stream, lay):
        first = chunk[:6]
        assert first[0::2] == first[1::2]  # each prompt twice in a row
        assert len(set(first)) == 3  # distinct prompts within a chunk
        assert chunk == first * 3  # the chunk repeated identically


def test_draws_are_a_pure_function_of_seed_and_position():
    d = np.random.default_rng(0).random(100)
    a = GaussianCurriculumSampler(layout(100), d, total_steps=50, seed=3)
    b = GaussianCurriculumSampler(layout(100), d, total_steps=50, seed=3)
    c = GaussianCurriculumSampler(layout(100), d, total_steps=50, seed=4)
    assert list(a) == list(b) != list(c)
    a.set_epoch(1)
    b.set_epoch(1)
    assert list(a) == list(b)
    # a fresh sampler asked for one chunk gives what the stream gave there
    assert (
        c.chunk_draw(0, 7).indices.tolist()
        == GaussianCurriculumSampler(layout(100), d, total_steps=50, seed=4).chunk_draw(0, 7).indices.tolist()
    )


def test_gaussian_mean_difficulty_follows_mu():
    sampler = GaussianCurriculumSampler(layout(400, unique=8), np.arange(400), total_steps=50, sigma=0.1)
    draws = [sampler.chunk_draw(0, c) for c in range(50)]
    assert draws[0].mu == 0.0 and draws[-1].mu == 1.0
    early = np.mean([d.difficulty.mean() for d in draws[:10]])
    late = np.mean([d.difficulty.mean() for d in draws[-10:]])
    assert early < 0.2 and late > 0.8


def test_naive_walks_the_ranking_and_reaches_the_hardest_on_a_short_run():
    d = np.random.default_rng(5).permutation(100).astype(float)
    order = np.argsort(d)
    sampler = NaiveCurriculumSampler(layout(100, unique=4), d, total_steps=10)  # sees 40 of 100 rows
    draws = [sampler.chunk_draw(0, c) for c in range(10)]
    assert draws[0].indices.tolist() == order[:4].tolist()
    assert draws[-1].indices.tolist() == order[-4:].tolist()
    means = [dr.difficulty.mean() for dr in draws]
    assert means == sorted(means)


def test_naive_one_epoch_covers_every_row_once():
    sampler = NaiveCurriculumSampler(layout(40, unique=4), np.arange(40.0)[::-1], total_steps=10)
    assert sorted(list(sampler)[::2]) == list(range(40))


def test_naive_spreads_over_epochs():
    d = np.arange(40.0)
    sampler = NaiveCurriculumSampler(layout(40, unique=4), d, total_steps=30)  # 3 epochs of 10 steps
    sampler.set_epoch(2)
    assert sampler.chunk_draw(2, 9).indices.tolist() == [36, 37, 38, 39]
    assert sampler.chunk_draw(0, 0).indices.tolist() == [0, 1, 2, 3]
    assert 0 < sampler.chunk_draw(1, 0).indices[0] < 36


def test_uniform_ignores_difficulty():
    sampler = UniformSampler(layout(400, unique=8), np.arange(400.0), total_steps=50)
    means = [sampler.chunk_draw(0, c).difficulty.mean() for c in range(50)]
    assert abs(np.mean(means[:15]) - np.mean(means[-15:])) < 0.15


def test_unknown_total_steps_is_a_clear_error():
    sampler = GaussianCurriculumSampler(layout(), np.arange(40.0), total_steps=lambda: 0)
    with pytest.raises(ValueError, match="total number of optimizer steps"):
        next(iter(sampler))


def test_state_dict_refuses_another_stream():
    a = GaussianCurriculumSampler(layout(), np.arange(40.0), total_steps=5, seed=1)
    b = GaussianCurriculumSampler(layout(), np.arange(40.0), total_steps=5, seed=2)
    with pytest.raises(ValueError, match="seed=1"):
        b.load_state_dict(*a.state_dict())
