"""``params`` from the command line: the parameters ``--set`` takes, from the declarations."""
from __future__ import annotations

from ..cli_exit import EXIT_OK
from ..cli_input import FMU_KINDS, declarations_of


def cmd_params(args) -> int:
    for fmu in ([args.fmu] if args.fmu else FMU_KINDS):
        decls = declarations_of(fmu)
        print(f"{fmu} parameters (--set {fmu}.NAME=VALUE):")
        rows = []
        for v in decls:
            if v.causality != "parameter":
                continue
            if v.labels:
                default, rng = v.label(v.start), " | ".join(v.labels)
            elif isinstance(v.start, bool):
                default, rng = str(v.start).lower(), "true | false"
            else:
                default, rng = f"{v.start:g}", v.range_text()
            rows.append((v.name, v.unit, rng, default, v.description))
        w = [max(len(r[i]) for r in rows) for i in range(4)]
        print(f"  {'name':{w[0]}}  {'unit':{w[1]}}  {'range':{w[2]}}  {'default':{w[3]}}  description")
        for r in rows:
            print(f"  {r[0]:{w[0]}}  {r[1]:{w[1]}}  {r[2]:{w[2]}}  {r[3]:{w[3]}}  {r[4]}")
        print()
    return EXIT_OK
