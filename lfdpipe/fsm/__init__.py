"""The finite-state-machine spec of a learned skill (``fsm.json``, schema ``lfdpipe.fsm/2``).

* :mod:`lfdpipe.fsm.spec` — the spec as dataclasses, to and from plain JSON;
* :mod:`lfdpipe.fsm.schema` — the JSON Schema, generated from the dataclasses and shipped as
  ``lfdpipe/fsm/fsm.schema.json``;
* :mod:`lfdpipe.fsm.validate` — schema and semantic checks (``lfdpipe fsm validate``);
* :mod:`lfdpipe.fsm.show` — the human table of states (``lfdpipe fsm show``);
* :mod:`lfdpipe.fsm.runtime` — executing a spec (Alg. 3) with no simulator.
"""
