"""Argument types shared by the ``orbit`` subcommands (``type=`` of ``add_argument``): one
parser per kind of value, each with the message argparse shows for a bad one."""

from __future__ import annotations

import argparse


def threshold(text: str):
    if text.lower() in ("none", "off"):
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0 or 'none'; got {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0 or 'none'; got {text!r}")
    return value


def min_frames(text: str):
    if text.lower() in ("none", "off"):
        return None
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of frames >= 1 or 'none'; got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of frames >= 1 or 'none'; got {text!r}")
    return value


def non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, not {text!r}")
    return value


def seed(text: str) -> int:
    try:
        value = int(text, 0)
        if value < 0:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed must be a non-negative integer; got {text!r}") from None
    return value


def frame_count(text: str) -> int:
    try:
        value = int(text)
        if value < 2:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"--frames must be an integer >= 2; got {text!r}") from None
    return value


def degrees(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"HFOV must be a number of degrees; got {text!r}") from None
    return value


def size(text: str) -> tuple[int, int]:
    try:
        w, h = text.lower().split("x")
        w, h = int(w), int(h)
        if w <= 0 or h <= 0:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 640x360 (WIDTHxHEIGHT); got {text!r}") from None
    return w, h
