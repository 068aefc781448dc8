"""``orbit annotate``: ground truth for a new 360° video, the paper's rig SfM (Sec. 3.2-3.3).

One module per stage: :mod:`.frames` (decode the range), :mod:`.faces` (cut cube faces and
cross-validation crops), :mod:`.refusals` (static / cut / too short / too dark), :mod:`.rig`
(rig SfM on keyframes), :mod:`.segments` (register the other frames, interpolate the rest),
:mod:`.gravity` (up = -y), :mod:`.scale` (--scale, --camera-height, depth hook),
:mod:`.crossval` (single-camera SfM on crops, supplement threshold), :mod:`.report`,
:mod:`.recipe`, and :mod:`.pipeline` (:func:`annotate`); :mod:`.catalog` annotates a catalogue of
videos in chunks (``--catalog``). See docs/annotation.md.
"""
