"""The ``landslide-vv`` command line: the layer on top of solver, cases and reports.

``cli.main`` builds the parser from one module per command (each with ``add_parser`` and
``run``), with the options several commands share in ``cli.common``.
"""
