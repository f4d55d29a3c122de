"""YAML for files that may be hostile: yaml.safe_load with a bound on alias expansion.

A few hundred bytes of anchors and aliases (`b1: &b1 [*b0, *b0, ...]`, nine levels deep) compose
into a graph of a hundred nodes that stands for billions: PyYAML builds it at once, but every
reader that walks the result (a validation, a copy, a dump) walks the expansion, for hours. So a
document is refused, as a YAMLError whose problem line says why, when it has more than
MAX_ALIASES alias nodes, or when its aliases expand it by more than MAX_EXPANSION nodes beyond the
nodes written in the file. A file that uses an anchor as it is meant to (a value repeated a few
times) is far inside both bounds; rosbag2 metadata, ROS parameter files, knowledge and sweep files
use none at all.
"""
import yaml
from yaml.composer import ComposerError
from yaml.events import AliasEvent
from yaml.nodes import MappingNode, SequenceNode

MAX_ALIASES = 100
MAX_EXPANSION = 10_000


class BoundedSafeLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses a document past MAX_ALIASES aliases or MAX_EXPANSION nodes of
    expansion (ComposerError, a YAMLError), before anything is constructed."""

    def compose_node(self, parent, index):
        """SafeLoader.compose_node, counting the aliases (their bound is MAX_ALIASES)."""
        if self.check_event(AliasEvent):
            self._aliases = getattr(self, '_aliases', 0) + 1
            if self._aliases > MAX_ALIASES:
                event = self.peek_event()
                raise ComposerError(None, None, f'more than {MAX_ALIASES} YAML aliases: refused (an alias bomb?)',
                                    event.start_mark)
        return super().compose_node(parent, index)

    def compose_document(self):
        """SafeLoader.compose_document, then the expansion check of the whole node graph."""
        self._aliases = 0
        node = super().compose_document()
        if node is not None:
            _check_expansion(node)
        return node


def _children(node):
    if isinstance(node, SequenceNode):
        return node.value
    if isinstance(node, MappingNode):
        return [n for pair in node.value for n in pair]
    return ()


def _check_expansion(root):
    """Refuse a node graph whose expansion (every alias copied out) exceeds the nodes it holds by
    more than MAX_EXPANSION, or that holds itself (an alias inside its own anchor: every walk of
    it loops). Linear in the graph (each node's expanded size is computed once), and iterative:
    no recursion limit on a deep document."""
    size, open_, stack = {}, set(), [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            open_.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in _children(node))
            continue
        if key in size:
            continue
        if key in open_:   # in stack DFS an open node met again is an ancestor
            raise ComposerError(None, None, 'a YAML alias inside its own anchor (a recursive document): refused',
                                node.start_mark)
        open_.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in _children(node))
    extra = size[id(root)] - len(size)
    if extra > MAX_EXPANSION:
        raise ComposerError(None, None, f'YAML aliases expand the document by {extra} nodes, more than '
                            f'{MAX_EXPANSION}: refused (an alias bomb?)', root.start_mark)


def safe_load(stream):
    """yaml.safe_load with BoundedSafeLoader: a YAMLError for a malformed file or an alias bomb."""
    return yaml.load(stream, Loader=BoundedSafeLoader)
