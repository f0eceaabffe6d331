"""The thin ``drowsy`` command line: argument parsing, progress bars, messages."""
