"""``python -m sitl.cli ...`` is ``runway-sitl ...``."""

from sitl.cli import main

raise SystemExit(main())
