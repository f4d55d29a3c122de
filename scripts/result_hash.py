"""One sha256 of 24 in-process runs (6 controllers x seeds 1, 2 x both scenarios, 2,000 steps):
their events and end figures. A change that should change no result (a move, a speed-up) leaves
it as it was; compare it at two commits:

    . ./activate && python scripts/result_hash.py
    git worktree add /tmp/old <commit>
    PYTHONPATH=/tmp/old/launch_scripts:/tmp/old/world_sim:/tmp/old/caepso_ros:/tmp/old/caepso_common:$PYTHONPATH \\
        python scripts/result_hash.py

The other checkout's packages come first on the path (its own source, this workspace's messages and
knowledge files). Each run's line goes to stderr, the hash to stdout.
"""
import hashlib
import sys
import tempfile
from pathlib import Path

try:
    from launch_scripts.engines.inprocess import run_inprocess
except ImportError:             # before launch_scripts had its engines/ room
    from launch_scripts.engine_inprocess import run_inprocess
from launch_scripts.swarm import SwarmSpec

CONTROLLERS = ('random', 'linear', 'pso', 'aepso', 'caepso', 'oracle')


def main():
    digest = hashlib.sha256()
    for controller in CONTROLLERS:
        for seed in (1, 2):
            for scenario in ('homogeneous', 'heterogeneous'):
                spec = SwarmSpec(controller=controller).with_world(seed=seed, max_steps=2000, scenario=scenario)
                with tempfile.TemporaryDirectory() as out:
                    summary = run_inprocess(spec, out_dir=out)
                    summary = summary[0] if isinstance(summary, tuple) else summary
                    digest.update(Path(out, 'events.jsonl').read_bytes())
                for key in ('rescued', 'eliminated', 'steps_run', 'ended'):
                    digest.update(repr(summary.get(key)).encode())
                print(controller, seed, scenario, 'rescued', summary.get('rescued'), file=sys.stderr)
    print(digest.hexdigest())


if __name__ == '__main__':
    main()
