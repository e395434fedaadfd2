"""Run the flycas benchmarks (same as `flycas bench`); see flycas/bench.py for what is measured.

    python benchmarks/bench.py [--json] [--no-sweep]
"""

import sys

from flycas.cli import main

sys.exit(main(["bench", *sys.argv[1:]]))
