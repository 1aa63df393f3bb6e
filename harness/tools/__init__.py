"""Old command paths, kept so that commands written before the harness was split into
``studies``, ``interop`` and ``bench`` go on working.  Nothing lives here: each module
forwards to its new home."""
