"""The experimenter's console: watch and steer a running session from a browser.

A separate process (``soie console --store DIR``, or ``soie session run ... --console``)
serving a local web page over Starlette and uvicorn. It reads the session's live channel
(:mod:`soie.data.live`), its LSL streams and its store, and sends controls over the store's
control channel (:mod:`soie.data.control`); it imports nothing of the session runner, and
only the command line imports it. The modules:

- :mod:`soie.console.watch`: what it watches (:class:`~soie.console.watch.SessionWatch`);
- :mod:`soie.console.streams`: the LSL streams' health (:class:`~soie.console.streams.LslWatch`);
- :mod:`soie.console.app`: the web application (:func:`~soie.console.app.make_app`);
- :mod:`soie.console.serve`: serving it, and starting it as a process
  (:func:`~soie.console.serve.serve`, :func:`~soie.console.serve.spawn_console`).
"""
