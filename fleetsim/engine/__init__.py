"""SimPy engine: the timeline and the two steppers (``agents`` and ``vectorized``)."""
