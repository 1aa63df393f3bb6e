"""The FMUs with other masters, from the command line: ``ssp`` (the SSP archive and the
cross-check folders) and ``fuzz`` (random FMI call sequences on the FMUs' binaries)."""
from __future__ import annotations

from ..cli_exit import EXIT_FAILED, EXIT_OK
from ..cli_fmus import fmus_for
from ..cli_input import check_output, check_positive


def cmd_ssp(args) -> int:
    from ..interop.crosscheck import write_cross_check
    from ..interop.ssp import write_ssp
    check_output("--out", args.out)
    check_output("--fmu-dir", args.fmu_dir)
    fmus = fmus_for(args, roles=("plant", "controller", "reference"))
    path = write_ssp(args.out / "loop.ssp", fmus)
    print(f"wrote {path} (SystemStructure.ssd: the Fig. 7 contact experiment; variants "
          "fig4_pressure.ssd, fig5_freespace.ssd, fig6_contact.ssd, fig8_contact.ssd)")
    for folder in write_cross_check(fmus, args.out / "cross-check").values():
        print(f"wrote {folder} (FMI cross-check files: _in.csv, _ref.csv, _ref.opt)")
    return EXIT_OK


def cmd_fuzz(args) -> int:
    from ..interop.fuzz import fuzz
    for option in ("--sequences", "--batch", "--length", "--timeout"):
        check_positive(option, getattr(args, option[2:]))
    check_output("--fmu-dir", args.fmu_dir)
    fmus = fmus_for(args, roles=("plant", "controller", "reference"))
    figures = fuzz(fmus, args.seed, args.sequences, args.batch, args.length, args.timeout,
                   not args.no_foreign_states, echo=lambda s: print(s, flush=True))
    print(f"sequences {figures['sequences']}, calls {figures['calls']}, crashes {len(figures['crashes'])}, "
          f"hangs {len(figures['hangs'])}, contradictions {len(figures['contradictions'])}")
    for kind in ("crashes", "hangs", "contradictions"):
        for line in figures[kind][:20]:
            print(f"{'crash' if kind == 'crashes' else kind[:-1]}: {line}")
    return EXIT_FAILED if figures["crashes"] or figures["hangs"] or figures["contradictions"] else EXIT_OK
