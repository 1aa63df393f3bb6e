"""``python -m harness.tools.linearise``: the old path of ``python -m harness.studies.linearise``
(the sampled closed loop linearised at rest), forwarded there."""
from harness.studies.linearise import main

if __name__ == "__main__":
    raise SystemExit(main())
