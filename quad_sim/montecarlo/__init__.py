"""Monte Carlo robustness studies and a fair baseline comparison (ROS-free).

* :mod:`.spec`     -- the sweep file (plain YAML) and its validation;
* :mod:`.sampling` -- seeded variants: everything random about a run follows from its seed;
* :mod:`.runner`   -- batches of runs stepped together ((B,) arrays), on-the-fly metrics,
  divergence masking, and the executors (serial, local processes, Dask);
* :mod:`.report`   -- per-scheme tables, per-run CSV/JSON, box and CDF plots;
* :mod:`.tune`     -- one bandwidth rule for every observer (``quad-gpebo tune``);
* :mod:`.bench`    -- the batch speed-up (``quad-gpebo bench``);
* :mod:`.commands` -- ``quad-gpebo sweep`` and ``quad-gpebo tune``.
"""

from .runner import Job, execute, plan_jobs, run_batch, run_variant
from .sampling import Variant, run_seed, sample_variant, sample_variants
from .spec import SweepSpec, load_sweep, sweep_from_dict

__all__ = ["SweepSpec", "load_sweep", "sweep_from_dict", "Variant", "run_seed", "sample_variant",
           "sample_variants", "Job", "plan_jobs", "run_batch", "run_variant", "execute"]
