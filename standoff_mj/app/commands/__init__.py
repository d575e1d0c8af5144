"""One module per ``standoff-mj`` command: ``run``, ``scenarios``/``show``, ``sweep``, ``demo``,
``replay``, ``export``.

Each exposes ``add_parser(subparsers)`` (its arguments and help) and ``main(args) -> exit
code``; :mod:`standoff_mj.app.cli` only assembles them and maps errors to exit codes.
"""
