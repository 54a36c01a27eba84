"""The ``drake-dmp`` command line: one module per command, :mod:`.cli` the entry point."""
