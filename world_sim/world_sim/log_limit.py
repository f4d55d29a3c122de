"""Rate-limited warnings for refused messages."""
import time


def warn_limited(node, text, period=2.0):
    """A warning for a refused message, each distinct text at most once per period: under a flood
    a log line per message costs the world more than the check itself, and what a
    flood repeats is the same few lines."""
    seen = node.__dict__.setdefault('_warned', {})
    now = time.monotonic()
    if now - seen.get(text, -period) >= period:
        if len(seen) > 10000:
            seen.clear()
        seen[text] = now
        node.get_logger().warning(text)
