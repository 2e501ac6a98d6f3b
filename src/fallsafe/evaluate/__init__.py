"""Evaluation: stability regions (regions of attraction) under pushes."""

from fallsafe.evaluate.config import RegionConfig
from fallsafe.evaluate.region import RegionResult, bisect_threshold, evaluate_region

__all__ = ["RegionConfig", "RegionResult", "bisect_threshold", "evaluate_region"]
