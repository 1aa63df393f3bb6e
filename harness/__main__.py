import sys

try:
    from .cli import main
except KeyboardInterrupt:           # Ctrl-C while the modules load: nothing has run yet
    print("python -m harness: stopped by SIGINT while starting; nothing was run or written", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
