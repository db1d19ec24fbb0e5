"""Batches of episodes: one store, one resumable runner, one table writer, and their users.

- :mod:`.store` — the JSONL result store (one fsynced line per record, partial last line
  repaired, exclusive lock, atomic whole-file writes);
- :mod:`.runner` — :func:`~.runner.run_batch`: specs with keys, the ones not yet in the store
  run in-process, in a ``spawn`` pool or on Ray, each finished record appended;
- :mod:`.tables` — markdown tables of records;
- :mod:`.suite` (``tacman-drake eval``), :mod:`.sweep` (``tacman-drake sweep``, overrides as YAML
  overlays) and :mod:`.experiments` (the ``diagrams/`` experiment scripts) — thin users of the
  three.

Import the submodules directly (``from tacman_drake.batch import suite``); this package module
imports nothing, so that the store and the tables stay importable without pydrake.
"""
