"""System identification of a bench device: excitation signals (:mod:`.signals`), model kinds
as data (:mod:`.kinds`, with the servo's and the drive's simulators in :mod:`.servo` and
:mod:`.drive`), the fit (:mod:`.fit`), the recording it reads (:mod:`.recording`) and the
profile it writes (:mod:`.profile`). Pure computation except the last two."""
