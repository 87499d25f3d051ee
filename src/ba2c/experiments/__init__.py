"""The paper's experiments: specs as data, a resumable grid runner (local processes or
Ray), statistics, plots and the report.

>>> from ba2c.experiments import EXPERIMENTS, expand, run_grid
"""

from .runner import RunSpec, expand, run_grid
from .specs import EXPERIMENTS, ExperimentSpec, Variant, get_spec, load_spec_file

__all__ = [
    "EXPERIMENTS",
    "ExperimentSpec",
    "RunSpec",
    "Variant",
    "expand",
    "get_spec",
    "load_spec_file",
    "run_grid",
]
