"""Exchange knowledge models with other Bayesian-network tools.

Reading goes through pgmpy's readers (BIF, XMLBIF, Hugin NET; UAI has its own small reader)
and :func:`from_pgmpy`; writing goes through pgmpy's writers, with the fixes listed in
``docs/format.md`` (section "Interchange"):

==========  =====================  ==========================================================
format      suffixes               notes
==========  =====================  ==========================================================
``bif``     ``.bif``               states kept; exact numbers
``xmlbif``  ``.xmlbif``, ``.xml``  states kept verbatim (pgmpy's writer would rewrite them)
``net``     ``.net``               Hugin; full precision (pgmpy's writer rounds to 8 decimals)
``uai``     ``.uai``               no names or states; tables in the order of the UAI spec
==========  =====================  ==========================================================

Every reader accepts gzipped files (``.gz`` after the suffix, or gzip content).

One module per direction and format family:

===================  ==================================================================
module               what it does
===================  ==================================================================
``names``            valid knowledge names and states for foreign ones; portable names
``readers``          network files -> pgmpy networks (format detection, gzip, UAI)
``pgmpy_import``     pgmpy network -> knowledge model (:func:`import_network`)
``yaml_writer``      knowledge model -> YAML text (:func:`to_yaml`)
``exporters``        knowledge model -> network files (:func:`export_network`)
``_common``          formats, suffixes, tolerances and the error helpers they share
===================  ==================================================================

>>> import knowledge
>>> from knowledge.interchange import to_yaml
>>> model = knowledge.loads(to_yaml(knowledge.loads('''
... geoplan: 1
... domain: {name: demo, version: "1"}
... variables:
...   A: {states: ["yes", "no"], prior: [0.1, 0.9]}
... ''')))
>>> model.variables["A"].states
('yes', 'no')
>>> safe_state(">=7.5")
'>=7.5'
>>> portable_name("R[2,3,#0]"), tiled_name("R__r2_c3_i0")
('R__r2_c3_i0', 'R[2,3,#0]')
"""

from __future__ import annotations

from ._common import FORMATS, KEYED_MAX_ROWS, KEYED_MAX_STATES, NETWORK_SUFFIXES, RENORMALISE_TOLERANCE, \
    scalar_text
from .exporters import export_network, to_pgmpy_template, uai_variable_order
from .names import portable_name, safe_name, safe_state, tiled_name
from .pgmpy_import import from_pgmpy, import_network
from .readers import read_network
from .yaml_writer import to_yaml

__all__ = [
    "NETWORK_SUFFIXES", "FORMATS", "KEYED_MAX_ROWS", "KEYED_MAX_STATES", "RENORMALISE_TOLERANCE",
    "read_network", "from_pgmpy", "import_network", "to_yaml",
    "to_pgmpy_template", "export_network",
    "safe_name", "safe_state", "portable_name", "tiled_name", "uai_variable_order", "scalar_text",
]
