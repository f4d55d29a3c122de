"""The training phase of the learned knowledge (SPEC 4.5): worlds of the training seeds, the window
model fitted on them, its threshold and quality from held-out worlds, one file.

Training is simulation: it reads each training world's ground truth (which areas hold a survivor)
as labels, and the map its robots would perceive at step 0 as inputs. No mission is run, since the
model needs only the perceived maps and where the survivors are; the fit takes seconds.
"""
import hashlib
import json

from caepso_ros.core import learned
from caepso_ros.knowledge_io import load_knowledge, save_learned

from world_sim.core.world import World

# Held-out worlds for the threshold and the quality figures: seeds used by no protocol set
# (training 1-20, testing 1001-1020, the checks of tests 2001+, 5001+).
VALIDATION_OFFSET = 900000


def world_maps(world_config, seeds):
    """(perceived maps at step 0, survivor-area labels) of the worlds of these seeds."""
    maps, labels = [], []
    for seed in seeds:
        world = World(world_config.with_(seed=seed))
        maps.append(list(world.observe(world.robot_ids[0]).initial_map))
        labels.append([1.0 if v > 0 else 0.0 for v in world.true_credit.ravel().tolist()])
    return maps, labels


def learned_training_key(world_config, seeds):
    """What a learned knowledge file was fitted from (the world apart from the seed, the seeds, the
    feature definition, and the code that fits it: experiment.code_sha256 and this file):
    a file with another key is fitted again."""
    from caepso_common.joinkey import file_sha256
    from .experiment import code_sha256
    text = json.dumps({'world': world_config.with_(seed=0).as_params(), 'seeds': list(seeds),
                       'features': learned.FEATURES, 'lambda': learned.RIDGE_LAMBDA,
                       'validation_offset': VALIDATION_OFFSET, 'code_sha256': code_sha256(),
                       'fit_sha256': file_sha256(__file__)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def fit(world_config, seeds, software=''):
    """LearnedKnowledge fitted on the worlds of seeds, threshold and quality from held-out worlds."""
    maps, labels = world_maps(world_config, seeds)
    weights = learned.fit_weights(maps, labels, world_config.grid)
    val_seeds = [VALIDATION_OFFSET + s for s in seeds]
    vmaps, vlabels = world_maps(world_config, val_seeds)
    threshold = learned.choose_threshold(weights, vmaps, vlabels, world_config.grid)
    quality = {'held_out': learned.ranking_quality(weights, vmaps, vlabels, world_config.grid, threshold),
               'training': learned.ranking_quality(weights, maps, labels, world_config.grid, threshold)}
    provenance = {'software': software, 'phase': 'training', 'kind': 'learned window model',
                  'training_key': learned_training_key(world_config, seeds),
                  'seeds': list(seeds), 'validation_seeds': val_seeds, 'ridge_lambda': learned.RIDGE_LAMBDA,
                  'scenario': world_config.scenario, 'noise': world_config.noise,
                  'world': dict(p.split('=', 1) for p in world_config.with_(seed=0).as_params())}
    return learned.LearnedKnowledge(weights, world_config.grid, threshold, quality, provenance)


def train_learned(world_config, seeds, out_file, software=''):
    """Fit and save; returns the LearnedKnowledge."""
    k = fit(world_config, seeds, software)
    save_learned(out_file, k)
    return k


def learned_matches(path, world_config, seeds):
    """True if path is a learned knowledge file fitted on exactly these worlds."""
    try:
        k = load_knowledge(path)
    except (OSError, ValueError):
        return False
    return (isinstance(k, learned.LearnedKnowledge)
            and k.provenance.get('training_key') == learned_training_key(world_config, seeds))


def with_threshold(k, threshold):
    """The same model with another threshold (the protocol's threshold ablation); the provenance
    says so."""
    prov = dict(k.provenance, threshold_of_fit=k.threshold, threshold_note='set by hand for the ablation')
    return learned.LearnedKnowledge(k.weights, k.grid, threshold, k.quality, prov)
