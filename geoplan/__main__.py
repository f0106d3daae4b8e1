"""``python -m geoplan``: the command line (see :mod:`geoplan.cli`)."""

from geoplan._cli_safety import console

if __name__ == "__main__":  # pragma: no cover
    console()
