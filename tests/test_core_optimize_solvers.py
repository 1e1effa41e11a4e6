"""Properties both optimisers must have: seeded determinism, whole-population calls, honest nfev, bounds, history."""

import numpy as np
import pytest

from colpitts_core.batch import BatchEvaluator
from colpitts_core.optimize import PSOConfig, SSOConfig, gain_bounds, particle_swarm, shark_smell
from colpitts_core.scenario import Scenario

SOLVERS = {"sso": (shark_smell, SSOConfig), "pso": (particle_swarm, PSOConfig)}
BOX = [(0.0, 1.0), (0.0, 5.0)]


class Recorder:
    """A vectorised objective that remembers every call's population."""

    def __init__(self, function):
        self.function = function
        self.calls = []

    def __call__(self, points):
        self.calls.append(np.array(points))
        return self.function(points)


def boundary_bowl(p):
    # Minimum on the wall x0 = 0 at x1 = 2 (the shape of the tuning problem), value 1.
    return (p[:, 0] + 0.5) ** 2 + (p[:, 1] - 2.0) ** 2 + 0.75


@pytest.fixture(scope="module")
def short_evaluator():
    return BatchEvaluator(Scenario(t_final=2.0))


@pytest.mark.parametrize("name", SOLVERS)
def test_same_seed_same_result_bit_for_bit_and_other_seeds_differ(name, short_evaluator):
    solve, config_class = SOLVERS[name]
    config = config_class(population=8, iterations=4)
    bounds = gain_bounds(b=0.8)
    first = solve(short_evaluator, bounds, config=config, rng=3)
    again = solve(short_evaluator, bounds, config=config, rng=np.random.default_rng(3))
    other = solve(short_evaluator, bounds, config=config, rng=4)
    assert first.x.tobytes() == again.x.tobytes() and first.fun == again.fun
    assert first.history.tobytes() == again.history.tobytes() and first.nfev == again.nfev
    assert first.history.tobytes() != other.history.tobytes()


@pytest.mark.parametrize("name", SOLVERS)
def test_nfev_counts_every_candidate_and_every_call_is_a_whole_population(name, short_evaluator):
    solve, config_class = SOLVERS[name]
    config = config_class(population=6, iterations=3)
    recorder = Recorder(short_evaluator)
    before = short_evaluator.nfev
    result = solve(recorder, gain_bounds(b=0.8), config=config, rng=0)
    sizes = [len(c) for c in recorder.calls]
    assert result.nfev == sum(sizes) == short_evaluator.nfev - before == config.evaluations(2)
    # Initial population, then per iteration: SSO probes + (Y and Z points), PSO the swarm.
    calls_per_iteration = 2 if name == "sso" else 1
    assert len(sizes) == 1 + calls_per_iteration * config.iterations
    assert all(size >= config.population for size in sizes)
    assert result.history_nfev[-1] == result.nfev and result.history_nfev[0] == config.population


@pytest.mark.parametrize("name", SOLVERS)
def test_every_evaluated_point_is_in_the_box_and_the_best_so_far_is_honest(name):
    solve, config_class = SOLVERS[name]
    recorder = Recorder(boundary_bowl)
    result = solve(recorder, BOX, config=config_class(population=10, iterations=15), rng=1)
    points = np.concatenate(recorder.calls)
    assert np.all(points >= [0.0, 0.0]) and np.all(points <= [1.0, 5.0])
    values = boundary_bowl(points)
    assert result.fun == values.min() and boundary_bowl(result.x[None, :])[0] == result.fun
    assert len(result.history) == result.nit + 1 == 16
    assert np.all(np.diff(result.history) <= 0.0) and result.history[-1] == result.fun


@pytest.mark.parametrize("name", SOLVERS)
def test_finds_a_minimum_on_the_boundary(name):
    solve, config_class = SOLVERS[name]
    result = solve(boundary_bowl, BOX, config=config_class(population=20, iterations=40), rng=2)
    assert result.x[0] == 0.0  # projected onto the wall, not just near it
    assert result.x[1] == pytest.approx(2.0, abs=1e-3)
    assert result.fun == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("name", SOLVERS)
def test_callback_sees_each_iteration_and_can_stop_the_run(name):
    solve, config_class = SOLVERS[name]
    seen = []

    def callback(intermediate):
        seen.append(intermediate.nit)
        return intermediate.nit == 3

    result = solve(boundary_bowl, BOX, config=config_class(population=5, iterations=10), rng=0, callback=callback)
    assert seen == [1, 2, 3] and result.nit == 3 and "callback" in result.message


@pytest.mark.parametrize("name", SOLVERS)
@pytest.mark.parametrize(
    ("field", "value"), [("population", 1), ("iterations", 0), ("population", 2.5), ("iterations", True)]
)
def test_config_rejects_bad_sizes_naming_the_field(name, field, value):
    _, config_class = SOLVERS[name]
    with pytest.raises(ValueError, match=field):
        config_class(**{field: value})


@pytest.mark.parametrize("name", SOLVERS)
def test_nan_costs_are_never_selected(name):
    solve, config_class = SOLVERS[name]

    def holes(p):
        values = boundary_bowl(p)
        return np.where(p[:, 1] > 3.0, np.nan, values)

    recorder = Recorder(holes)
    result = solve(recorder, BOX, config=config_class(population=10, iterations=10), rng=0)
    assert np.isfinite(result.fun) and result.x[1] <= 3.0
    # Every diverged candidate (NaN here, +inf as well) is counted, and only those.
    points = np.concatenate(recorder.calls)
    assert result.ndiverged == np.count_nonzero(points[:, 1] > 3.0) > 0
    assert solve(boundary_bowl, BOX, config=config_class(population=10, iterations=3), rng=0).ndiverged == 0
