"""The command line (DESIGN.md section 5 contract): ``cranifsm`` and ``python -m cranifsm``.

- ``app``: the parser's assembly and ``main()``, which maps errors to the exit statuses;
- one module per subcommand (``simulate``, ``campaign``, ``tune``, ``report``, ``export``, ``bench``),
  each with ``add_parser(subparsers)`` and ``run(args) -> exit status``;
- ``output``: what several subcommands share (output paths checked before anything starts, atomic
  writes, the summary's text and JSON).

Exit status: 0 the procedure reached ``done``; 3 it ended in ``fault`` (or ``aborted`` after one);
2 bad input (one line on stderr naming where, what and why; nothing started); 1 any other error.
"""

from cranifsm.cli.app import main

__all__ = ["main"]
