"""geoplan's knowledge layer: the language domain experts write, its compiler and its engines.

>>> import knowledge
>>> model = knowledge.loads('''
... geoplan: 1
... domain: {name: demo, version: "1"}
... variables:
...   L: {role: target, states: [dry, wet], prior: [0.7, 0.3]}
... ''')
>>> model.targets
['L']
"""

from typing import TYPE_CHECKING, Any

from .errors import Diagnostic, ExpansionTooLarge, GeoplanError, InferenceError, KnowledgeError

# Nothing heavy at import: the loader, the compiler (pgmpy) and the rest load on first
# use, so that ``geoplan --help`` and ``geoplan validate`` start fast.
_LAZY = {
    "load": "loader", "loads": "loader", "validate": "loader",
    "KnowledgeModel": "language", "Domain": "language", "Variable": "language", "Plate": "language",
    "Density": "language", "Kernel": "language", "Sensor": "language", "CELL": "language",
    "TiledNetwork": "compiler", "template_network": "compiler", "expand_kernel_table": "compiler",
    "node_name": "names", "parse_node_name": "names", "count_node_name": "names", "NodeName": "names",
}

_SUBMODULES = frozenset({"compiler", "errors", "inference", "interchange", "language", "loader", "names", "schema",
                         "_yaml"})

if TYPE_CHECKING:  # pragma: no cover
    from .compiler import TiledNetwork, expand_kernel_table, template_network
    from .language import CELL, Density, Domain, Kernel, KnowledgeModel, Plate, Sensor, Variable
    from .loader import load, loads, validate
    from .names import NodeName, count_node_name, node_name, parse_node_name


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from importlib import import_module

        value = getattr(import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:  # 'knowledge.language' and the like, as after 'import knowledge.language'
        from importlib import import_module

        return import_module(f".{name}", __name__)
    raise AttributeError(f"module 'knowledge' has no attribute '{name}'")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = [
    # loading
    "load", "loads", "validate",
    # the language
    "KnowledgeModel", "Domain", "Variable", "Plate", "Density", "Kernel", "Sensor", "CELL",
    # compilation
    "TiledNetwork", "template_network", "expand_kernel_table",
    # names of tiled copies
    "node_name", "parse_node_name", "count_node_name", "NodeName",
    # errors
    "GeoplanError", "KnowledgeError", "ExpansionTooLarge", "InferenceError", "Diagnostic",
]
