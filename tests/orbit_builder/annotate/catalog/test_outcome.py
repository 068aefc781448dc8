"""builder/annotate/catalog/outcome.py: statuses and causes from the exception's type, never its message."""

from __future__ import annotations

import signal

import pytest

from orbit_builder.annotate.catalog.outcome import ChunkCause, ChunkStatus, VideoStatus, failure_of, video_status
from orbit_dataset.errors import (ChecksumMismatchError, NetworkError, NotFullSphereError, OrbitFileNotFoundError,
                                  SfmError, ShotCutError, VideoTooDarkError)


@pytest.mark.parametrize("exc, stage, status, field, value", [
    (VideoTooDarkError("x"), "annotate", ChunkStatus.REFUSED, "refusal", "too_dark"),
    (ShotCutError("x"), "annotate", ChunkStatus.REFUSED, "refusal", "cut"),
    (NotFullSphereError("x"), "annotate", ChunkStatus.REFUSED, "refusal", "not-full-sphere"),
    (NetworkError("x"), "fetch", ChunkStatus.UNFETCHABLE, "source_status", "unreachable"),
    (ChecksumMismatchError("x"), "fetch", ChunkStatus.UNFETCHABLE, "source_status", "checksum-mismatch"),
    (OrbitFileNotFoundError("x"), "fetch", ChunkStatus.UNFETCHABLE, "source_status", "missing-local"),
    (SfmError("x"), "annotate", ChunkStatus.FAILED, "error_type", "SfmError"),
    (KeyError("x"), "annotate", ChunkStatus.FAILED, "error_type", "KeyError"),
])
def test_failure_of_reads_the_type(exc, stage, status, field, value):
    got, cause = failure_of(exc, stage)
    assert got == status and getattr(cause, field) == value
    assert ChunkCause.from_dict(cause.to_dict()) == cause


def test_a_dead_worker_is_described_from_its_signal():
    cause = ChunkCause.worker_died(-signal.SIGKILL)
    assert (cause.signal, cause.exit_code) == ("SIGKILL", -9) and "killed by SIGKILL" in cause.describe()


def test_video_status_from_its_chunks():
    S = ChunkStatus
    assert video_status([S.DONE, S.SKIPPED]) == VideoStatus.DONE
    assert video_status([S.DONE, S.CRASHED]) == VideoStatus.PARTIAL
    assert video_status([S.REFUSED, S.REFUSED]) == VideoStatus.REFUSED
    assert video_status([S.REFUSED, S.FAILED]) == VideoStatus.FAILED
    assert video_status([S.PENDING]) == VideoStatus.FAILED
    assert video_status([]) == VideoStatus.EMPTY
    assert S.REFUSED.final and not S.CRASHED.final and not S.REFUSED.ok
