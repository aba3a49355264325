"""YAML read strictly: a key given twice in one mapping and alias bombs are refused.

PyYAML keeps the last of two equal keys (a second ``solver:`` mapping silently replaces the first)
and expands aliases (``&a``/``*a``) by reference, so a few lines can stand for billions of values
(the "billion laughs"), harmless until something prints them. :class:`StrictLoader` is PyYAML's
safe loader — libyaml's C parser where PyYAML has it (the same documents, ~10x faster) — that
refuses both, naming the file and the line(s).
"""

from __future__ import annotations

from typing import IO, Any

import yaml

#: The most values a document may stand for once its aliases are expanded.
MAX_VALUES = 10**6

_Base: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class YamlRefused(yaml.YAMLError):
    """A document that is valid YAML but not a config vanet reads: :attr:`line` (1-based) or None."""

    def __init__(self, message: str, line: int | None = None):
        super().__init__(message)
        self.line = line


class StrictLoader(_Base):  # type: ignore[misc, valid-type]
    """The safe loader, refusing duplicate keys and documents that expand past :data:`MAX_VALUES`."""

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        """A mapping whose keys are distinct (merge keys ``<<`` may be overridden, as YAML says)."""
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                line = key_node.start_mark.line + 1
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: SafeConstructor refuses it below
                    continue
                if first is not None:
                    where = f"on line {line}" if first == line else f"on lines {first} and {line}"
                    raise YamlRefused(f"key {str(key)[:80]!r} given twice, {where}", line)
                seen[key] = line
        return super().construct_mapping(node, deep=deep)

    def get_single_data(self) -> Any:
        """The document, refused before it is built if its aliases expand past the bound."""
        node = self.get_single_node()
        if node is None:
            return None
        values = _expanded(node)
        if values > MAX_VALUES:
            raise YamlRefused(
                f"its aliases (*name) expand to {values:.3g} values, more than the "
                f"{MAX_VALUES:.0e} a config may hold",
                node.start_mark.line + 1,
            )
        return self.construct_document(node)


def _expanded(root: Any) -> int:
    """How many values ``root`` stands for with every alias expanded (each node sized once)."""
    sizes: dict[int, int] = {}
    stack = [(root, False)]
    while stack:  # post-order without recursion: documents may nest deeper than Python's stack
        node, done = stack.pop()
        if id(node) in sizes and not done:
            continue
        children = _children(node)
        if done:
            sizes[id(node)] = 1 + sum(sizes.get(id(c), 1) for c in children)
            continue
        sizes[id(node)] = 1  # on the path: a recursive alias counts once (built as a cycle)
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in sizes)
    return sizes[id(root)]


def _children(node: Any) -> list[Any]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def load(stream: str | bytes | IO[str]) -> Any:
    """The YAML document in ``stream``, read by :class:`StrictLoader`.

    Raises:
        yaml.YAMLError: Not YAML (PyYAML's errors) or refused (:class:`YamlRefused`).
    """
    loader = StrictLoader(stream)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


__all__ = ["MAX_VALUES", "StrictLoader", "YamlRefused", "load"]
