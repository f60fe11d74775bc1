import itertools

import pytest

from trl_curriculum.layout import ChunkLayout


def simulate(layout: ChunkLayout, epochs: int):
    """Walk batches the way Trainer + GRPOTrainer do: returns {(epoch, chunk): optimizer step}."""
    steps, global_step = {}, 0
    for epoch in range(epochs):
        batches = layout.micro_steps_per_epoch
        for micro in range(batches):
            chunk = micro // layout.repeat_count
            if micro % layout.repeat_count == 0:
                steps[(epoch, chunk)] = global_step
            if (micro + 1) % layout.gradient_accumulation_steps == 0 or micro + 1 == batches:
                global_step += 1
    return steps, global_step


@pytest.mark.parametrize(
    "rows, unique, repeat, accum",
    [(40, 2, 1, 1), (40, 4, 2, 2), (41, 3, 1, 4), (30, 2, 6, 2), (25, 5, 3, 2)],
)
def test_step_of_chunk_matches_the_trainer_loop(rows, unique, repeat, accum):
    layout = ChunkLayout(rows, unique, 2, repeat, accum)
    expected, total = simulate(layout, epochs=3)
    assert total == 3 * layout.steps_per_epoch
    for (epoch, chunk), step in expected.items():
        assert layout.step_of_chunk(epoch, chunk) == step
    for run_steps in range(1, total + 1):
        trained = [key for key, step in expected.items() if step < run_steps]
        assert layout.chunks_in_run(run_steps) == len(trained)


def test_resume_position_is_where_the_trainer_skips_to():
    layout = ChunkLayout(40, 4, 2, 1, 2)  # 10 chunks, 5 steps per epoch
    assert layout.steps_per_epoch == 5
    assert layout.micro_step_at(7) == (1, 4)
    assert layout.epoch_of_step(10) == 2


def test_too_few_rows_for_one_chunk():
    with pytest.raises(ValueError, match="3 rows, fewer than the 4 unique prompts"):
        ChunkLayout(3, 4, 2, 1, 1)


def test_len_matches_repeat_sampler():
    from trl.trainer.utils import RepeatSampler

    for rows, unique, gens, repeat in itertools.product([7, 12], [1, 3], [1, 2], [1, 4]):
        layout = ChunkLayout(rows, unique, gens, repeat, 1)
        reference = RepeatSampler(list(range(rows)), gens, batch_size=unique, repeat_count=repeat)
        assert layout.samples_per_epoch == len(reference) == len(list(reference))
