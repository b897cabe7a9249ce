"""Defaults shared by the Python API and the command line, each in one place.

A light module (no numpy): the command line reads it to build its help without importing the
model code.
"""

#: Random restarts per network of :func:`dftwin.ddmodel.train_ddmodel` (trainbr networks): the one
#: default of the Python API, ``dftwin train --restarts`` and the model builders (the CLI's value of
#: old; the Python function defaulted to 5).
DEFAULT_RESTARTS = 8
