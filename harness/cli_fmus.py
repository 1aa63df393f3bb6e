"""The FMUs a command runs: the user's (``--plant``, ``--controller``) checked, else the
project's of the kind ``--fmus`` names, built or reused."""
from __future__ import annotations

import sys
from pathlib import Path

from .cli_exit import MissingExtra
from .cli_input import UsageError, check_fmu_file, check_output


def check_fmus(args, need_fmu_dir: bool = True, scenarios=None) -> None:
    """The user's FMUs (--plant, --controller) are FMUs, load on this platform and offer
    what the loop needs of their role (``paper.interface``) for ``scenarios`` (default:
    every experiment of the paper)."""
    from .paper.interface import InterfaceError, check_fmu
    for option in ("plant", "controller"):
        path = getattr(args, option, None)
        if path is not None:
            check_fmu_file(f"--{option}", path)
            try:
                check_fmu(option, path, scenarios)
            except InterfaceError as e:
                raise UsageError(f"--{option} {path}: {e}") from None
    user_all = getattr(args, "plant", None) is not None and getattr(args, "controller", None) is not None
    if need_fmu_dir and not user_all:         # with both FMUs the user's, nothing is built
        check_output("--fmu-dir", args.fmu_dir)


def fmus_for(args, roles=("plant", "controller")) -> dict:
    """The FMUs to run: the user's (--plant, --controller) where given, else the project's of
    the kind --fmus names (the Python FMUs in --fmu-dir, the standalone C ones in
    --fmu-dir/c), reused while their sources are unchanged."""
    import build_fmu
    user = {r: getattr(args, r, None) for r in roles if getattr(args, r, None) is not None}
    if len(user) == len(roles):
        return {r: Path(p) for r, p in user.items()}
    kind = getattr(args, "fmus", "python")
    folder = args.fmu_dir / "c" if kind == "c" else args.fmu_dir
    try:
        built, fresh = build_fmu.current_kind(args.fmu_dir, kind, rebuild=getattr(args, "rebuild", False))
    except build_fmu.ForeignFileError as e:
        raise UsageError(f"--fmu-dir: {e}") from None
    except build_fmu.NoCompiler as e:
        raise MissingExtra(f"--fmus c: the standalone C FMUs are built here and need a C compiler: {e} "
                           "(--fmus python runs the Python FMUs)") from None
    what = "standalone C FMUs" if kind == "c" else "Python FMUs"
    print(f"{'built' if fresh else 'reusing'} the {what} in {folder}"
          + ("" if fresh else " (sources unchanged; --rebuild to build anyway)"), file=sys.stderr)
    return {**{r: built[r] for r in built}, **{r: Path(p) for r, p in user.items()}}


def kinds_text(fmus: dict) -> str:
    """Which kind of FMU each of plant and controller is: "c", "python" or "plant c, controller other"."""
    from fmu_build.standalone import kind_of
    kinds = {r: kind_of(fmus[r]) for r in ("plant", "controller")}
    return kinds["plant"] if len(set(kinds.values())) == 1 else ", ".join(f"{r} {k}" for r, k in kinds.items())
