"""The command line's commands, one module a job: ``experiments`` (run, all, faults),
``studies`` (sweep, envelope), ``interop`` (ssp, fuzz), ``bench``, ``build``, ``params``.
Each ``cmd_NAME(args)`` takes the parsed options of ``python -m harness NAME`` and returns
its exit code; ``harness/cli.py`` builds the parser and calls them."""
