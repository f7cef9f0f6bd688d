"""Outputs: the one Parquet schema, the atomic run folder, the manifest, the MOVES export."""
