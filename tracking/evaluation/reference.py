"""The published figures the evaluations compare with, as data.

Inertial-robotic tracking: Passon, Schauer, Seel (2020), doi:10.3389/frobt.2020.554639,
Tables 1-2 (medians over all subjects) and section 4.3.2 (heading-offset error).
Optical-exoskeleton tracking: Cortes et al., Table 5 (marker position RMS per dataset) and
Table 6 (upper-arm pose error, mean over the datasets).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PaperMedians:
    """One of the inertial paper's error medians per method: conventional (fixed shoulder)
    and hybrid (inertial-robotic)."""

    conventional: float
    hybrid: float


# Table 1: shoulder position error, median, cm; per movement type
INERTIAL_SHOULDER_ERROR_CM = {"proper": PaperMedians(3.9, 3.7), "compensatory": PaperMedians(20.1, 4.1)}
# Table 2: elbow-angle error, median, deg
INERTIAL_ELBOW_ERROR_DEG = {"proper": PaperMedians(9.3, 2.3), "compensatory": PaperMedians(16.3, 3.6)}
# section 4.3.2: heading-offset error of the hybrid method, median absolute, deg
INERTIAL_HEADING_ERROR_DEG = {"proper": 1.4, "compensatory": 2.7}


@dataclass(frozen=True)
class MarkerRms:
    """Marker position RMS, mm, of the acromion marker m0 and the upper-arm marker m1."""

    m0: float
    m1: float


# Table 5: the article's marker position RMS in E per Table 2 dataset, mm
OPTICAL_MARKER_RMS_MM = {"SAbAd": MarkerRms(0.89, 1.75), "SFE": MarkerRms(0.60, 1.97), "SIR": MarkerRms(0.88, 1.35),
                         "COMB": MarkerRms(0.97, 3.24)}
# Table 6: the article's upper-arm pose error in the m0 frame, mean of the datasets
OPTICAL_ARM_POSITION_RMS_MM = 1.10
OPTICAL_ARM_ORIENTATION_RMS_DEG = 0.89
