"""``orbit annotate --catalog``: many long videos, in chunks, on local processes or Ray, resumable.

One module per step: :mod:`.rows` (read and check the catalogue), :mod:`.sources` (fetch once,
checksum, frame count), :mod:`.chunks` (the pure chunk plan), :mod:`.state` (folders, done markers,
resume), :mod:`.worker` (one chunk's work, the same on every engine), :mod:`.engine` (local worker
processes; Ray through :mod:`orbit_builder.ray_tasks`), :mod:`.outcome` (typed statuses and causes),
:mod:`.report` (the driver's catalogue.json, summary.txt, recipe.json), :mod:`.progress`,
:mod:`.plan` (``--plan``'s predictions) and :mod:`.run` (:func:`~.run.annotate_catalogue`).
See docs/catalogue.md.
"""
