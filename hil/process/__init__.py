"""The process as a whole: its exit codes, the signals that end it cleanly, and standard
streams that cannot be written. Imports only ``hil.errors`` and ``links.errors``."""
