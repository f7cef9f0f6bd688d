"""Pure, vectorised physics: no SimPy, pandas or I/O. One quantity per module."""
