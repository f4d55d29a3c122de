"""The knowledge files shipped with launch_scripts (its knowledge/ folder, installed in share/):
which one `caepso run`, the launch file and the sweeps take, and where it is.

Here, not in the CLI, so that the launch file (launch_args) and the batches (sweep) find them
without importing the command line.
"""
import os

# the bundled knowledge of `caepso run` and the launch file: the learned kind (SPEC 4.5), which
# changes what CAEPSO does, trained under the default noise; the model trained under
# illusion-sourced and the paper's direction counts (aepso-illusion-homogeneous.yaml) stay beside it,
# selectable by --knowledge
DEFAULT_KNOWLEDGE = 'learned-illusion-uncertain-homogeneous.yaml'
PAST_KNOWLEDGE = 'aepso-illusion-homogeneous.yaml'


def bundled_knowledge(name=DEFAULT_KNOWLEDGE):
    """A knowledge file shipped with launch_scripts (installed share/ or the source tree): the
    default one, or PAST_KNOWLEDGE for the paper's kind."""
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.path.join(here, '..', 'knowledge', name)]
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.insert(0, os.path.join(get_package_share_directory('launch_scripts'), 'knowledge', name))
    except Exception:
        pass
    for c in candidates:
        if os.path.exists(c):
            # realpath, not abspath: with --symlink-install `here` is a symlink, and a lexical '..'
            # would name a folder next to the link instead of the one exists() looked at
            return os.path.realpath(c)
    return ''
