"""Published parameter sets as data, each with its citation (one place for each fact)."""
