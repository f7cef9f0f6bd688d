"""From runs to answers: curves, hyperbola fits, the method comparison, SHED reconstruction."""
