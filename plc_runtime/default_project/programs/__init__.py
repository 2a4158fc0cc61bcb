"""User programs. A project names them as ``module:Class`` (``spray_cascade:SprayCascade``)."""
