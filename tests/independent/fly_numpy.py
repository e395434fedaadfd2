"""The independent NumPy model lives in :mod:`flycas.baselines.fly_numpy` (it is also the benchmark baseline);
this name is an alias of that module."""

import sys

from flycas.baselines import fly_numpy as _module

sys.modules[__name__] = _module
