"""``bench`` from the command line: speed, overhead, memory and accuracy figures."""
from __future__ import annotations

from ..cli_exit import EXIT_FAILED, EXIT_OK
from ..cli_fmus import fmus_for
from ..cli_input import check_output, check_positive
from ..cli_output import Progress


def cmd_bench(args) -> int:
    from ..bench.bench import main as bench
    check_positive("--reps", args.reps)
    check_output("--out", args.out)
    check_output("--fmu-dir", args.fmu_dir)
    fmus = fmus_for(args, roles=("plant", "controller", "reference"))
    figures = bench(args.reps, fmus, with_profile=args.profile, progress=Progress("bench", 1),
                    out=args.out / "bench.json")
    return EXIT_OK if figures else EXIT_FAILED
