"""Sub-commands of ``retouch-console``, one module per job (see :mod:`retouch_console.cli`)."""
