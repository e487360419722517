"""Dynamic parameter identification: logs, preprocessing, base parameters, estimators, excitation.

    run = robodyn.identification.identify(model, "log.csv", method="physical", out_dir="out/")
    print(run.summary())
    run = robodyn.identification.identify_stream(model, "big.parquet", method="ols")  # chunk by chunk

The workflow, from excitation design to validation, is the documentation's identification page.
"""

from .base import BaseParameters, find_base_parameters
from .data import IdentificationWarning, MotionLog, check_log, load_log
from .estimators import OLS, WLS, PhysicallyConsistent, Regularized
from .excitation import Excitation, ExcitationLimits, design_excitation, random_excitation
from .physical import is_physical
from .preprocess import Samples, prepare
from .report import Validation, parameters_json, validate
from .result import IdentificationResult
from .streaming import StreamedSamples
from .workflow import Identification, identify, identify_stream

__all__ = [
    "BaseParameters", "Excitation", "ExcitationLimits", "Identification", "IdentificationResult",
    "IdentificationWarning", "MotionLog", "OLS", "PhysicallyConsistent", "Regularized", "Samples", "StreamedSamples",
    "Validation", "WLS", "check_log", "design_excitation", "find_base_parameters", "identify", "identify_stream",
    "is_physical", "load_log", "parameters_json", "prepare", "random_excitation", "validate",
]
