"""The live scope in a browser: a Bokeh server page on a running bench (``hil run --web``,
``hil scope RUN_DIR``).

The page reads what the bench already shares and nothing else: the tick rows in the
controller's shared-memory ring, peeked read-only without consuming them (:mod:`.ring`), the
``words`` block (overruns), ``events.jsonl`` as it grows and, when the server runs inside
``hil run``, the supervisor's last snapshot (device counters). The real-time loop never waits
for it: the controller pushes rows into the ring whatever the page does, and a slow or closed
browser only costs the server's own thread.

Modules: :mod:`.access` (host, token, origins: no Bokeh), :mod:`.ring` (the read-only peek),
:mod:`.feed` (what one run shows, polled by the server), :mod:`.page` (the Bokeh document),
:mod:`.server` (the Bokeh server in a thread, the stop request).
"""
