"""The learned knowledge (SPEC 4.5): a window model of the illusion, fitted in training, used by
CAEPSO in testing.

- the fit is deterministic and ranks survivor areas on held-out worlds far better than the raw
  perceived credit does (the model learned something the credit does not say);
- a robot scores a window exactly as the fit does (the same float), and its mask starts from
  those scores;
- a bad or mismatched file is refused in one line, by the loader and by a robot node (exit 2);
- a CAEPSO swarm with the learned file runs identically in-process and distributed.
"""
import subprocess

import pytest
import yaml

import helpers
from caepso_ros.core import learned
from caepso_ros.core.caepso import CAEPSOController
from caepso_ros.knowledge_io import KnowledgeError, load_knowledge, save_learned
from caepso_ros.core.params import ControllerParams
from launch_scripts.engines.inprocess import run_inprocess
from launch_scripts.batch.learning import VALIDATION_OFFSET, fit, with_threshold, world_maps
from launch_scripts.swarm import SwarmSpec
from world_sim.core.config import WorldConfig
from world_sim.core.world import World

TRAIN = list(range(1, 9))          # fewer worlds than the protocol's 20: the fit takes seconds
HELD_OUT = list(range(7001, 7006))  # worlds of no other seed list


@pytest.fixture(scope='module')
def model():
    return fit(WorldConfig(), TRAIN, software='test')


@pytest.fixture(scope='module')
def model_file(model, tmp_path_factory):
    path = tmp_path_factory.mktemp('learned') / 'learned.yaml'
    save_learned(path, model)
    return str(path)


def _raw_precision(maps, labels):
    """Top-K precision of ranking areas by the perceived credit itself."""
    out = []
    for values, lab in zip(maps, labels):
        k = int(sum(lab))
        order = sorted(range(len(values)), key=lambda i: (-values[i], i))
        out.append(sum(lab[i] for i in order[:k]) / k)
    return sum(out) / len(out)


def test_the_fit_is_deterministic_and_ranks_held_out_worlds(model):
    again = fit(WorldConfig(), TRAIN, software='test')
    assert again.weights == model.weights and again.threshold == model.threshold
    assert model.provenance['seeds'] == TRAIN
    assert model.provenance['validation_seeds'] == [VALIDATION_OFFSET + s for s in TRAIN]
    maps, labels = world_maps(WorldConfig(), HELD_OUT)
    q = learned.ranking_quality(model.weights, maps, labels, 25, model.threshold)
    raw = _raw_precision(maps, labels)
    # the illusion makes the raw credit rank a survivor's ring above the survivor: the model must
    # undo that on worlds it never saw. Under the default noise (weights and jitter it cannot
    # undo) it was measured at precision@k 0.84, recall 0.78 (raw 0.03): bounds with margin
    assert raw < 0.4, raw
    assert q['precision_at_k'] >= 0.7 and q['precision_at_k'] > raw + 0.4, (q, raw)
    assert q['recall'] >= 0.65, q


def test_the_fit_holds_under_other_noise_weights_and_times(model):
    """Features divided by the window's maximum: the shape of the illusion counts, not its size
    (k(t) grows every step; the a, b shift of the protocol)."""
    for config in (WorldConfig(noise_a=0.05, noise_b=0.2), WorldConfig(illusion_warmup=5000)):
        maps, labels = world_maps(config, HELD_OUT)
        q = learned.ranking_quality(model.weights, maps, labels, 25)
        assert q['precision_at_k'] >= 0.65, (config, q)   # measured 0.80 and more


def test_a_robot_scores_as_the_fit_and_starts_its_mask_from_it(model):
    world = World(WorldConfig(seed=7003))
    obs = world.observe(0)
    ctl = CAEPSOController(0, ControllerParams(), 7003, knowledge=model)
    ctl.step(obs, [])
    values, _ = ctl.mask()
    scores = model.score_map(obs.initial_map)
    window = learned.map_windows(obs.initial_map, 25)[obs.area_row * 25 + obs.area_col]
    assert window == list(obs.window_credit)       # the robot's window is its area's feature window
    for i, s in enumerate(scores):
        if i != obs.area_row * 25 + obs.area_col:   # its own area may have fallen already
            assert values.flat[i] == (s if s >= model.threshold else 0.0)
    true = world.true_credit.ravel()
    positive = [i for i in range(625) if values.flat[i] > 0]
    assert sum(true[i] > 0 for i in positive) >= 0.8 * sum(true > 0)


def test_the_threshold_decides_what_is_worth_exploiting(model):
    zero = with_threshold(model, 0.0)
    obs = World(WorldConfig(seed=7004)).observe(0)
    ctl = CAEPSOController(0, ControllerParams(), 7004, knowledge=zero)
    ctl.step(obs, [])
    ctl_t = CAEPSOController(0, ControllerParams(), 7004, knowledge=model)
    ctl_t.step(obs, [])
    assert (ctl.mask()[0] > 0).sum() > (ctl_t.mask()[0] > 0).sum()


def _mutated(model_file, change):
    doc = yaml.safe_load(open(model_file))
    change(doc)
    return yaml.safe_dump(doc)


BAD = {
    'weights_short': lambda d: d['weights'].pop(),
    'weight_nan': lambda d: d['weights'].__setitem__(3, float('nan')),
    'weight_string': lambda d: d['weights'].__setitem__(0, 'x'),
    'version': lambda d: d.update(version=2),
    'features': lambda d: d.update(features='window7-max-normalised+offmap+bias'),
    'grid': lambda d: d.update(grid=-1),
    'threshold': lambda d: d.update(threshold='high'),
    'unknown_key': lambda d: d.update(extra=1),
    'missing_weights': lambda d: d.pop('weights'),
}


@pytest.mark.parametrize('case', sorted(BAD))
def test_a_bad_learned_file_is_refused_in_one_line(model_file, tmp_path, case):
    p = tmp_path / f'{case}.yaml'
    p.write_text(_mutated(model_file, BAD[case]))
    with pytest.raises(KnowledgeError) as exc:
        load_knowledge(p)
    msg = str(exc.value)
    assert msg.startswith(f'{p}: ') and '\n' not in msg, msg


def test_the_file_round_trips(model, model_file):
    k = load_knowledge(model_file)
    assert isinstance(k, learned.LearnedKnowledge)
    assert k.weights == model.weights and k.threshold == model.threshold and k.grid == 25
    assert k.quality == model.quality


def test_a_robot_node_refuses_a_learned_file_of_another_map_in_one_line(model_file):
    """A 25 x 25 model on a 20 x 20 map (size 400): one line naming both grids, exit 2."""
    r = subprocess.run([helpers.exe('caepso_ros', 'robot'), '--ros-args', '-r', '__ns:=/robot_0',
                        '-p', 'robot_id:=0', '-p', 'controller:=caepso', '-p', 'size:=400',
                        '-p', f'knowledge_file:={model_file}'],
                       env=helpers.ros_env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and '25 x 25' in lines[0] and '20 x 20' in lines[0], r.stderr
    assert 'Traceback' not in r.stderr + r.stdout


def test_learned_knowledge_changes_the_run(model_file):
    spec = SwarmSpec(controller='caepso').with_world(seed=1001, max_steps=1500)
    with_lk, _ = run_inprocess(SwarmSpec(controller='caepso', knowledge_file=model_file).with_world(
        seed=1001, max_steps=1500))
    without, _ = run_inprocess(spec)
    assert with_lk['knowledge'] is True
    assert with_lk['rescue_steps'] != without['rescue_steps']


@pytest.mark.timeout(600)
def test_a_learned_swarm_runs_identically_in_both_engines(model_file, tmp_path):
    from test_engines import assert_same_run, make_spec, ros_run
    spec = make_spec('caepso', 1001, knowledge=model_file)
    run_inprocess(spec, out_dir=str(tmp_path / 'inprocess'))
    ros_run(spec, tmp_path / 'ros')
    summary, events = assert_same_run(tmp_path / 'inprocess', tmp_path / 'ros', spec)
    assert summary['knowledge'] is True and summary['rescued'] > 0, summary
