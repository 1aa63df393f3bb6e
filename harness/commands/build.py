"""``build`` from the command line: both kinds of the project's FMUs, built always (the other
commands reuse them while their sources are unchanged)."""
from __future__ import annotations

from ..cli_exit import EXIT_OK
from ..cli_input import UsageError, check_output


def cmd_build(args) -> int:
    import build_fmu
    check_output("--fmu-dir", args.fmu_dir)
    try:
        fmus, _ = build_fmu.current_fmus(args.fmu_dir, rebuild=True, runtime=args.runtime)
        for role, path in fmus.items():
            print(f"built Python {role} FMU: {path}")
        try:
            fmus, _ = build_fmu.current_kind(args.fmu_dir, "c", rebuild=True)
        except build_fmu.NoCompiler as e:
            print(f"skipped the standalone C FMUs ({e}): --fmus c needs them")
            return EXIT_OK
    except build_fmu.ForeignFileError as e:
        raise UsageError(f"--fmu-dir: {e}") from None
    for role, path in fmus.items():
        print(f"built standalone C {role} FMU: {path}")
    return EXIT_OK
