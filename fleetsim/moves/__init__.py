"""Everything MOVES: its convention of the aggregate method (and, as they come, its bundled
tables, zone weather, default fleets and the cumTVVCoeffs export). Nothing outside this package
needs to know MOVES' table names or conventions."""
