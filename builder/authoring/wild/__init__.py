"""Authoring material of the ``wild`` release: real 360° videos (feature masks in :mod:`.masks`)."""
