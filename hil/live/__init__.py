"""The live view: a page on 127.0.0.1 that draws the bus as a run goes.

* :mod:`hil.live.feed`: what the page has not drawn yet, bounded (pure).
* :mod:`hil.live.listener`: a python-can listener that decodes every frame with the DBC,
  checks E2E and intrusion, and fills the feed.
* :mod:`hil.live.page`: the Bokeh document (panels, signal picker, message table, status).
* :mod:`hil.live.server`: Bokeh's server in its own process (``hil live``), and the harness's
  handle on it (``hil run --live``).
"""
