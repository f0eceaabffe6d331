"""Drowsiness detectors: five recurrent sequence classifiers over a window's capsules,
their cross-validated benchmark (``drowsy sweep-configs``), the final detector and
sliding-window detection over a whole recording (``drowsy detect``)."""
