"""Save redesign results to JSON and load them back without loss: the path of
:func:`pamix.save_result` and :func:`pamix.load_result` (:mod:`pamix.result`); the file
format is :mod:`pamix.io.results`."""

from __future__ import annotations

from .io.results import FORMAT
from .result import load_result, result_from_dict, result_to_dict, save_result, summary_dict

__all__ = [
    "FORMAT",
    "save_result",
    "load_result",
    "result_to_dict",
    "result_from_dict",
    "summary_dict",
]
