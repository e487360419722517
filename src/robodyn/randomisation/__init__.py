"""Domain randomisation: specs of uncertain worlds, physical sampling, scenarios, sweeps that run on
local processes or Ray, sensitivity analysis, robust tuning.

    spec = load_spec("spec.toml")
    result = run_sweep(spec, "panda-tracking", n=1000, out_dir="out/")
    print(result.summary()); write_report(result, "out/")

Specs, sampling and robust tuning are explained on the documentation's sim-to-real page.
"""

from .family import Family
from .identified import Identified
from .scenarios import SCENARIOS, Delayed, Incline, Outcome, PandaPush, PandaTracking, Scenario, get_scenario
from .spec import Distribution, Parameter, Spec, SpecError, load_spec, parse_spec, spec_from_dict
from .store import SweepError
from .sweep import SweepResult, run_sweep, wilson_interval
from .world import KINDS, Payload, World

__all__ = [
    "Delayed", "Distribution", "Family", "Identified", "Incline", "KINDS", "Outcome", "PandaPush", "PandaTracking", "Parameter",
    "Payload", "SCENARIOS", "Scenario", "Spec", "SpecError", "SweepError", "SweepResult", "World", "get_scenario",
    "load_spec", "parse_spec", "run_sweep", "spec_from_dict", "wilson_interval",
]
