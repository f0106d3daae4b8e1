"""Sizes the general engine builds at most (checked by the validator, docs/model.md section 3)."""

#: The largest joint state space of one cluster (the latent variables of a cell or of an instance).
MAX_CLUSTER = 4096
#: The largest link table (cell joint x kernel parent x instance joint) of one instance plate.
MAX_TABLE = 2_000_000
