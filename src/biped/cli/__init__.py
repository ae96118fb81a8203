"""The thin command-line layer (``biped ...``)."""
